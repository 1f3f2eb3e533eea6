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
        "usage: vm_workloads (rpl|lua|rhai) (fib|loop|calls|switch|waypoints|format|machine|pid|trig|strings|small_calls) N | rpl idle N | rpl wakeK N";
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
    if let Some(k) = what
        .strip_prefix("wake")
        .and_then(|k| k.parse::<usize>().ok())
    {
        waking_ticks(k, n as u64);
        return;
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
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let result = match (who.as_str(), f) {
        ("rpl", "switch") => {
            RplSwitch::new().rounds(n as u64);
            0
        }
        ("rpl", f) => rpl_call(&mut rpl_instance(), f, n),
        ("lua", "switch") => {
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
            "waypoints" | "formatting" | "machine" | "pid" | "trig" | "strings" | "small_calls",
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
    use rpl_vm::{Config, Linker, TickInputs, Vm};
    let src = "@Go; $A { wait 24h; } $B { wait 24h; } $C { wait 24h; }
        #@Go { join $A; join $B; join $C; }";
    let module = rpl_compiler::compile(src, "idle.rpl")
        .expect("compiles")
        .module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = Vm::new(
        rpl_vm::verify(module).expect("verifies"),
        l,
        Config::default(),
    )
    .expect("links");
    let go = vm.module().event("Go").expect("Go");
    vm.tick(&TickInputs {
        events: vec![(go, vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    let empty = TickInputs::default();
    let mut records = 0;
    for _ in 0..n {
        records += vm.tick(&empty).expect("tick").records.len();
    }
    println!("{records}");
}

/// `n` ticks of `k` behaviours that each wait one tick and go round again,
/// for the Ir of one behaviour-tick as `k` grows.
fn waking_ticks(k: usize, n: u64) {
    use rpl_vm::{Config, Linker, TickInputs, Vm};
    let mut src = String::from("var n: int = 0;\n@Go;\n");
    for i in 0..k {
        src.push_str(&format!("$W{i} {{ loop {{ n += 1; wait 10ms; }} }}\n"));
    }
    src.push_str("#@Go {\n");
    for i in 0..k {
        src.push_str(&format!("join $W{i};\n"));
    }
    src.push_str("}\n");
    let module = rpl_compiler::compile(&src, "wake.rpl")
        .expect("compiles")
        .module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut config = Config::default();
    config.limits.threads = k.max(1);
    config.budget = 10 * k as u64 + 1000;
    let mut vm = Vm::new(rpl_vm::verify(module).expect("verifies"), l, config).expect("links");
    let go = vm.module().event("Go").expect("Go");
    vm.tick(&TickInputs {
        events: vec![(go, vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    let empty = TickInputs::default();
    let mut runs = 0;
    for _ in 0..n {
        runs += vm.tick(&empty).expect("tick").stats.threads_run;
    }
    println!("{runs}");
}
