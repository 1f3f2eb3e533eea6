//! Scheduler costs: event dispatch latency against the number of rules,
//! and the idle tick against the number of waiting behaviours.
//! `cargo bench --bench schedule`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rpl::{Config, Linker, TickInputs, Value, Vm};
use std::hint::black_box;
use std::time::{Duration, Instant};

#[path = "workloads/mod.rs"]
mod workloads;
use workloads::{crowd, crowd_config, dispatcher, jobs, press_crowd, started};

fn vm(src: &str) -> Vm {
    let module = rpl::compile(src, "bench.rpl")
        .expect("bench program compiles")
        .module;
    let program = rpl::verify(module).expect("verifies");
    let mut l = Linker::new();
    l.allow_missing = true;
    // The scaling benches go past the default thread limit on purpose.
    let mut config = Config::default();
    config.limits.threads = config
        .limits
        .threads
        .max(program.module().behaviour_slots());
    Vm::new(program, l, config).expect("links")
}

/// `n` rules: `n - 1` on events that never occur, one on the detected
/// event, joining a behaviour whose first instruction is the measured end.
fn dispatch_program(n: usize) -> String {
    let mut s = String::from(
        "sensor button: bool;\n@Press [button] { when button { fire(); } }\n$React { }\n",
    );
    for i in 1..n {
        s.push_str(&format!(
            "@Idle{i}; $Idle{i} {{ }} #@Idle{i} {{ join $Idle{i}; }}\n"
        ));
    }
    s.push_str("#@Press { join $React; }\n");
    s
}

/// The inputs that set sensor 0, the button, to `v`.
fn button(v: i64) -> TickInputs {
    TickInputs {
        sensors: vec![(rpl::SensorId(0), Value::Int(v))],
        ..TickInputs::default()
    }
}

/// Times `iters` ticks whose sensor change dispatches the press (each after
/// an untimed tick that releases it).
fn press_ticks(vm: &mut Vm, up: &TickInputs, down: &TickInputs, iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        vm.tick(down).expect("tick");
        let t = Instant::now();
        black_box(vm.tick(up).expect("tick").records.len());
        total += t.elapsed();
    }
    total
}

fn dispatch(c: &mut Criterion) {
    let mut g = c.benchmark_group("dispatch_latency");
    for n in [1usize, 100, 10_000] {
        let mut vm = vm(&dispatch_program(n));
        let (up, down) = (button(1), button(0));
        vm.tick(&down).expect("tick");
        // Timed: the tick whose sensor change detects @Press, dispatches the
        // rule and runs $React to its end.
        g.bench_function(BenchmarkId::new("rules", n), |b| {
            b.iter_custom(|iters| press_ticks(&mut vm, &up, &down, iters))
        });
    }
    g.finish();
}

fn idle(c: &mut Criterion) {
    let mut g = c.benchmark_group("idle_tick");
    // 60,000 behaviours: each is a function, and a module holds at most
    // 65,535 (rpl_bytecode::limits).
    for n in [10usize, 1_000, 60_000] {
        let mut vm = started(&crowd("", n, "wait 24h;"), Config::default());
        let empty = TickInputs::default();
        g.bench_function(BenchmarkId::new("waiting_behaviours", n), |b| {
            b.iter(|| black_box(vm.tick(&empty).expect("tick").records.len()))
        });
    }
    g.finish();
}

fn host_tick(c: &mut Criterion) {
    let src = include_str!("../examples/elder_assistant.rpl");
    let mut g = c.benchmark_group("host_tick");
    let mut vm = vm(src);
    let empty = TickInputs::default();
    vm.tick(&TickInputs {
        sensors: vec![(rpl::SensorId(0), Value::Float(1.0))],
        ..TickInputs::default()
    })
    .expect("tick");
    g.bench_function("case_study_no_events", |b| {
        b.iter(|| black_box(vm.tick(&empty).expect("tick").records.len()))
    });
    // The same idle tick with a sensor set through a typed handle, as a
    // controller does every tick (the value does not change).
    let battery = vm.sensor::<f64>("battery").expect("battery");
    let mut inputs = TickInputs::default();
    g.bench_function("case_study_typed_sensor", |b| {
        b.iter(|| {
            inputs.clear();
            inputs.set(battery, 1.0);
            black_box(vm.tick(&inputs).expect("tick").records.len())
        })
    });
    let mut vm = vm_button();
    let up = TickInputs {
        sensors: vec![(rpl::SensorId(0), Value::Int(1))],
        ..TickInputs::default()
    };
    let down = TickInputs {
        sensors: vec![(rpl::SensorId(0), Value::Int(0))],
        ..TickInputs::default()
    };
    g.bench_function("sensor_change_joins_a_behaviour", |b| {
        b.iter_custom(|iters| press_ticks(&mut vm, &up, &down, iters))
    });
    g.finish();
}

fn vm_button() -> Vm {
    vm(&dispatch_program(1))
}

/// `k` behaviours that each wait one tick and go round again: the tick's
/// cost against the number of waking behaviours (per behaviour it should
/// stay flat).
fn waking(c: &mut Criterion) {
    let mut g = c.benchmark_group("waking_tick");
    for k in [10usize, 1_000, 10_000, 60_000] {
        let src = crowd("var n: int = 0;", k, "loop { n += 1; wait 10ms; }");
        let mut vm = started(&src, crowd_config(k));
        let empty = TickInputs::default();
        g.throughput(criterion::Throughput::Elements(k as u64));
        g.bench_function(BenchmarkId::new("behaviours", k), |b| {
            b.iter(|| black_box(vm.tick(&empty).expect("tick").stats.threads_run))
        });
    }
    g.finish();
}

/// A press dispatched while `k` behaviours are live (each waiting a day):
/// the dispatch's cost against the number of live behaviours; then the
/// same while a `>>` rule is live the whole time, over a rule that owns
/// none of them (`press_crowd`).
fn dispatch_live(c: &mut Criterion) {
    for (group, preemptor) in [
        ("dispatch_with_live_behaviours", false),
        ("dispatch_with_live_behaviours_and_a_live_preemptor", true),
    ] {
        let mut g = c.benchmark_group(group);
        for k in [10usize, 1_000, 10_000] {
            let mut vm = started(&press_crowd(k, preemptor), Config::default());
            let (up, down) = (button(1), button(0));
            g.bench_function(BenchmarkId::new("live", k), |b| {
                b.iter_custom(|iters| press_ticks(&mut vm, &up, &down, iters))
            });
        }
        g.finish();
    }
}

/// The fleet dispatcher of issue 36: 8 robot instances, a queue of 64,
/// and a burst of 64 jobs every 64 ticks, each job 8 ticks of a robot:
/// one iteration is a burst's 64 ticks, so the time per element is the
/// whole cost of one job (dispatch, queueing, release, its robot's life,
/// the activation's end) with its share of the ticks.
fn dispatcher_burst(c: &mut Criterion) {
    let mut g = c.benchmark_group("dispatcher");
    let mut vm = started(&dispatcher(8), crowd_config(8));
    let empty = TickInputs::default();
    let mut first = 0;
    g.throughput(criterion::Throughput::Elements(64));
    g.bench_function("8_instances_64_queue_per_burst", |b| {
        b.iter(|| {
            let burst = jobs(&vm, first, 64);
            first += 64;
            let mut n = vm.tick(&burst).expect("tick").records.len();
            for _ in 1..64 {
                n += vm.tick(&empty).expect("tick").records.len();
            }
            black_box(n)
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    dispatch,
    idle,
    host_tick,
    waking,
    dispatch_live,
    dispatcher_burst
);
criterion_main!(benches);
