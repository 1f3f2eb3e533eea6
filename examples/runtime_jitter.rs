//! Runs the case study on the real-time `Runtime` at a 1 ms period for a
//! few seconds and prints the tick lateness percentiles (BENCHMARKS.md).
//! With `poll`, a monitor thread reads `stats()` in a tight loop the whole
//! time, as a dashboard might.
//!
//! ```sh
//! cargo run --release --example runtime_jitter [SECONDS] [poll]
//! ```

use rpl::runtime::{Input, Runtime};
use rpl::{Config, Linker, Value, Vm};
use std::time::Duration;

fn main() {
    let secs: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let module = rpl::compile(include_str!("elder_assistant.rpl"), "elder_assistant.rpl")
        .expect("compiles")
        .module;
    let mut linker = Linker::new();
    linker.allow_missing = true;
    let vm = Vm::new(
        rpl::verify(module).expect("verifies"),
        linker,
        Config {
            period_us: 1_000,
            ..Config::default()
        },
    )
    .expect("links");
    let poll = std::env::args().any(|a| a == "poll");
    let rt = Runtime::builder(vm)
        .initial(Input::Sensor(rpl::SensorId(0), Value::Float(1.0)))
        .spawn()
        .expect("starts");
    // Drain the outputs as a host would.
    let outputs = rt.outputs().clone();
    let reader = std::thread::spawn(move || {
        let mut n = 0u64;
        while let Ok(o) = outputs.recv() {
            n += o.records.len() as u64;
        }
        n
    });
    let rt = std::sync::Arc::new(rt);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let monitor = poll.then(|| {
        let (rt, stop) = (rt.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut polls = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                std::hint::black_box(rt.stats());
                polls += 1;
            }
            polls
        })
    });
    std::thread::sleep(Duration::from_secs(secs));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let polls = monitor.map_or(0, |m| m.join().unwrap_or(0));
    let Ok(rt) = std::sync::Arc::try_unwrap(rt) else {
        unreachable!("the monitor has ended")
    };
    let s = rt.shutdown().stats;
    let records = reader.join().unwrap_or(0);
    println!(
        "{} ticks at 1 ms: lateness p50 {:?}, p99 {:?}, max {:?}; overruns {}; slowest tick {:?}; {records} records; {polls} stats() polls",
        s.ticks, s.lateness_p50, s.lateness_p99, s.lateness_max, s.overruns, s.worst_tick
    );
}
