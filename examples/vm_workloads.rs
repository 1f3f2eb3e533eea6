//! Runs one execution workload once, for instruction counting with
//! callgrind (see BENCHMARKS.md):
//!
//! ```sh
//! cargo build --release --example vm_workloads
//! valgrind --tool=callgrind target/release/examples/vm_workloads rpl loop 1000000
//! ```
//!
//! Counting at two sizes and subtracting gives the instructions per
//! operation without the start-up cost.

#[path = "../benches/workloads/mod.rs"]
mod workloads;
use workloads::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: vm_workloads (rpl|lua|rhai) (fib|loop|calls|switch|thread_switch|waypoints|format|format2|machine|machine_enum|nearest|log3|pid|trig|strings|small_calls) N | luac calls N | rpl idle N | rpl wakeK N | rpl quietwakeK N | rpl untilK N | rpl sensors4 N | rpl sensors4direct N | rpl holdK N | rpl pressK N | rpl preemptK N | rpl dispatchK N";
    let (Some(who), Some(what), Some(n)) = (
        args.get(1),
        args.get(2),
        args.get(3).and_then(|n| n.parse::<i64>().ok()),
    ) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    if (who.as_str(), what.as_str()) == ("rpl", "idle") {
        idle_ticks(n as u64);
        return;
    }
    for (prefix, trace) in [
        ("wake", rpl::Trace::Full),
        ("quietwake", rpl::Trace::Essential),
    ] {
        if let Some(k) = what
            .strip_prefix(prefix)
            .and_then(|k| k.parse::<usize>().ok())
        {
            waking_ticks(k, trace, n as u64);
            return;
        }
    }
    if let Some(k) = what
        .strip_prefix("hold")
        .and_then(|k| k.parse::<usize>().ok())
    {
        // `k` behaviours joined and waiting (`valgrind --tool=dhat`: the
        // live heap at its peak, at two `k`, differenced, per behaviour).
        let mut vm = started(&crowd("", k, "wait 24h;"), crowd_config(k));
        for _ in 0..n {
            vm.tick(&rpl::TickInputs::default()).expect("tick");
        }
        println!("{}", vm.module().behaviours.len());
        return;
    }
    if let Some(k) = what
        .strip_prefix("dispatch")
        .and_then(|k| k.parse::<usize>().ok())
    {
        dispatched(k, n as u64);
        return;
    }
    if what == "sensors4" {
        unchanged_sensors(n as u64);
        return;
    }
    if what == "sensors4direct" {
        unchanged_sensors_written(n as u64);
        return;
    }
    if let Some(k) = what
        .strip_prefix("until")
        .and_then(|k| k.parse::<usize>().ok())
    {
        blocked_untils(k, n as u64);
        return;
    }
    for (prefix, preemptor) in [("press", false), ("preempt", true)] {
        if let Some(k) = what
            .strip_prefix(prefix)
            .and_then(|k| k.parse::<usize>().ok())
        {
            presses(k, preemptor, n as u64);
            return;
        }
    }
    let f = match what.as_str() {
        "fib" => "fib",
        "loop" => "sum_loop",
        "calls" => "host_calls",
        "switch" => "switch",
        "waypoints" => "waypoints",
        "format" => "formatting",
        "machine" => "machine",
        "pid" => "pid",
        "trig" => "trig",
        "strings" => "strings",
        "small_calls" => "small_calls",
        "nearest" => "nearest",
        "machine_enum" => "machine_enum",
        "log3" => "log3",
        "format2" => "formatting2",
        "thread_switch" => "thread_switch",
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let result = match (who.as_str(), f) {
        // Two behaviours woken by the scheduler, `n` ticks.
        ("rpl", "switch") => {
            let mut vm = scheduled_switches();
            let empty = rpl::TickInputs::default();
            (0..n)
                .map(|_| vm.tick(&empty).expect("tick").stats.threads_run as i64)
                .sum()
        }
        // The interpreter's part only: threads resumed from Rust.
        ("rpl", "thread_switch") => {
            RplSwitch::new().rounds(n as u64);
            0
        }
        // Lua with `inc` through its own C API (`lua_pushcfunction`).
        ("luac", "host_calls") => lua_call(&lua_c_api(), "host_calls", n),
        ("rpl", f) => rpl_call(&mut rpl_instance(), f, n),
        ("lua", "switch" | "thread_switch") => {
            lua_switches(&lua(), n);
            0
        }
        ("lua", f) => lua_call(&lua(), f, n),
        ("rhai", "switch") => {
            eprintln!("Rhai has no coroutines");
            std::process::exit(2);
        }
        (
            "rhai",
            "waypoints" | "formatting" | "machine" | "pid" | "trig" | "strings" | "small_calls"
            | "nearest" | "machine_enum" | "log3" | "formatting2" | "thread_switch",
        ) => {
            eprintln!("the Rhai peer has only fib, loop and calls");
            std::process::exit(2);
        }
        ("rhai", f) => rhai_call(&rhai(), f, n),
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    println!("{result}");
}

/// `n` idle ticks through `Vm::tick` (three behaviours waiting a day, as
/// the scheduler bench's `idle_tick`), for the Ir of one idle tick.
fn idle_ticks(n: u64) {
    let mut vm = started(&crowd("", 3, "wait 24h;"), rpl::Config::default());
    let empty = rpl::TickInputs::default();
    let mut records = 0;
    for _ in 0..n {
        records += vm.tick(&empty).expect("tick").records.len();
    }
    println!("{records}");
}

/// `n` ticks of `k` behaviours that each wait one tick and go round again,
/// for the Ir of one behaviour-tick as `k` grows.
fn waking_ticks(k: usize, trace: rpl::Trace, n: u64) {
    let src = crowd("var n: int = 0;", k, "loop { n += 1; wait 10ms; }");
    let config = rpl::Config {
        trace,
        ..crowd_config(k)
    };
    let mut vm = started(&src, config);
    let empty = rpl::TickInputs::default();
    let mut runs = 0;
    for _ in 0..n {
        runs += vm.tick(&empty).expect("tick").stats.threads_run;
    }
    println!("{runs}");
}

/// `n` bursts of 64 jobs through the dispatcher of `k` robots (8: the
/// issue's 8 instances and 64-job queue), one burst every 64 ticks: at 8
/// robots and 8 ticks a job, each burst is done as the next arrives. For
/// the Ir of one job: dispatch, queueing, release, the robot's wake and
/// end, and the activation's end.
fn dispatched(k: usize, n: u64) {
    let mut vm = started(&workloads::dispatcher(k), crowd_config(k));
    let empty = rpl::TickInputs::default();
    let mut records = 0;
    for burst in 0..n {
        let inputs = workloads::jobs(&vm, (burst * 64) as i64, 64);
        records += vm.tick(&inputs).expect("tick").records.len();
        for _ in 1..64 {
            records += vm.tick(&empty).expect("tick").records.len();
        }
    }
    let done = vm
        .module()
        .global("done")
        .and_then(|g| vm.global(g).cloned());
    let Some(rpl::Value::Int(done)) = done else {
        unreachable!("`done` is an int global")
    };
    // Every burst but the last is done, and none was dropped.
    assert!(done as u64 >= n.saturating_sub(1) * 64, "{done} jobs done");
    assert_eq!(vm.counters().ignored[0], 0, "a job was dropped");
    println!("{records} {done}");
}

/// Four sensors (int, float, bool, string) and a behaviour waiting a day,
/// started: the VM and the sensors' handles.
type Four = (
    rpl::Sensor<i64>,
    rpl::Sensor<f64>,
    rpl::Sensor<bool>,
    rpl::Sensor<rpl::Str>,
);

fn four_sensors() -> (rpl::Vm, Four) {
    let src = "sensor a: int; sensor b: float; sensor c: bool; sensor d: string;
        @Go; $B { wait 24h; } #@Go { join $B; }";
    let vm = started(src, rpl::Config::default());
    let four = (
        vm.sensor::<i64>("a").unwrap(),
        vm.sensor::<f64>("b").unwrap(),
        vm.sensor::<bool>("c").unwrap(),
        vm.sensor::<rpl::Str>("d").unwrap(),
    );
    (vm, four)
}

/// `n` ticks in which the host writes four sensors (int, float, bool,
/// string) with the values they already have, through the typed handles,
/// into one `TickInputs` it keeps (the review's "four unchanged sensors");
/// the string is an `rpl::Str` made once, so writing it allocates nothing.
fn unchanged_sensors(n: u64) {
    let (mut vm, (a, b, c, d)) = four_sensors();
    let text = rpl::Str::unmetered("idle");
    let mut inputs = rpl::TickInputs::default();
    let mut idle = 0;
    for _ in 0..n {
        inputs.clear();
        inputs
            .set(a, 3)
            .set(b, 0.5)
            .set(c, true)
            .set(d, text.clone());
        idle += u64::from(vm.tick(&inputs).expect("tick").stats.threads_run == 0);
    }
    println!("{idle}");
}

/// `n` ticks of the same four sensors written straight into the VM
/// (`Vm::write`) with the values they hold: the host keeps no inputs.
fn unchanged_sensors_written(n: u64) {
    let (mut vm, (a, b, c, d)) = four_sensors();
    let text = rpl::Str::unmetered("idle");
    let none = rpl::TickInputs::default();
    let mut idle = 0;
    for _ in 0..n {
        vm.write(a, 3);
        vm.write(b, 0.5);
        vm.write(c, true);
        vm.write(d, text.clone());
        idle += u64::from(vm.tick(&none).expect("tick").stats.threads_run == 0);
    }
    println!("{idle}");
}

/// `n` ticks of `k` behaviours blocked in `wait until s > 0.5` while the
/// host writes the unchanged `s` every tick: the Ir of the ticks as `k`
/// grows (the review's "100 blocked `wait until`s").
fn blocked_untils(k: usize, n: u64) {
    let src = crowd("sensor s: float;", k, "wait until s > 0.5;");
    let mut vm = started(&src, crowd_config(k));
    let same = rpl::TickInputs {
        sensors: vec![(rpl::SensorId(0), rpl::Value::Float(0.25))],
        ..rpl::TickInputs::default()
    };
    let mut runs = 0;
    for _ in 0..n {
        runs += vm.tick(&same).expect("tick").stats.threads_run;
    }
    println!("{runs}");
}

/// `n` presses dispatched (each after a release) with `k` live behaviours,
/// and a live `>>` rule with `preemptor`: the Ir of one dispatch as `k`
/// grows.
fn presses(k: usize, preemptor: bool, n: u64) {
    let mut vm = started(&press_crowd(k, preemptor), rpl::Config::default());
    let sensor = |v: i64| rpl::TickInputs {
        sensors: vec![(rpl::SensorId(0), rpl::Value::Int(v))],
        ..rpl::TickInputs::default()
    };
    let (up, down) = (sensor(1), sensor(0));
    let mut records = 0;
    for _ in 0..n {
        records += vm.tick(&down).expect("tick").records.len();
        records += vm.tick(&up).expect("tick").records.len();
    }
    println!("{records}");
}
