//! Runs the case study on the real-time `Runtime` at a 1 ms period for a
//! few seconds and prints the tick lateness percentiles (BENCHMARKS.md).
//!
//! ```sh
//! cargo run --release --example runtime_jitter [SECONDS]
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
    let rt = Runtime::spawn(vm, Duration::from_millis(1));
    let inputs = rt.inputs();
    inputs.send(Input::Sensor(0, Value::Float(1.0)));
    // Drain the outputs as a host would.
    let outputs = rt.outputs().clone();
    let reader = std::thread::spawn(move || {
        let mut n = 0u64;
        while let Ok(o) = outputs.recv() {
            n += o.records.len() as u64;
        }
        n
    });
    std::thread::sleep(Duration::from_secs(secs));
    let (_, s) = rt.shutdown();
    let records = reader.join().unwrap_or(0);
    println!(
        "{} ticks at 1 ms: lateness p50 {:?}, p99 {:?}, max {:?}; overruns {}; slowest tick {:?}; {records} records",
        s.ticks, s.lateness_p50, s.lateness_p99, s.lateness_max, s.overruns, s.worst_tick
    );
}
