//! Replays the fuzz regressions on every `cargo test`. Each folder
//! `fuzz/regressions/<target>/` goes through that target's own body
//! (`fuzz/bodies/<target>.rs`, the code the fuzzer runs): a crash input
//! once fixed, and a few inputs from each corpus that reach deep. And
//! `fuzz/regressions/programs/*.rpl`, below: inputs
//! that once crashed, hung or ran out of memory, or that the hostile-input
//! reviews built by hand. Each must compile or be refused with
//! diagnostics, and a program that compiles runs 300 ticks, with its
//! detectors' sensors and every plain event toggled, under the default
//! limits, with the scheduler's invariants checked after every tick (a
//! debug build), within every per-tick limit, and without a panic.

use rpl::{Config, Linker, TickInputs, Value, Vm};
use rpl_bytecode::module::EventSource;
use std::path::Path;

#[path = "../../fuzz/bodies/c_paths.rs"]
mod c_paths;
#[path = "../../fuzz/bodies/compile.rs"]
mod compile;
#[path = "../../fuzz/bodies/differential.rs"]
mod differential;
#[path = "../../fuzz/bodies/load.rs"]
mod load;
#[path = "../../fuzz/bodies/record.rs"]
mod record;
#[path = "../../fuzz/bodies/run_generated.rs"]
mod run_generated;
#[path = "../../fuzz/bodies/scenario.rs"]
mod scenario;

/// Runs every file of `fuzz/regressions/<target>/` through `body`; a panic
/// names the file.
fn replay(target: &str, body: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/regressions")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} is empty", dir.display());
    for path in files {
        let data = std::fs::read(&path).expect("read");
        let name = path.display().to_string();
        if let Err(e) = std::panic::catch_unwind(|| body(&data)) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("{name}: the {target} target panics: {msg}");
        }
    }
}

#[test]
fn the_c_paths_regressions_pass() {
    replay("c_paths", c_paths::run);
}

#[test]
fn the_compile_regressions_pass() {
    replay("compile", compile::run);
}

#[test]
fn the_differential_regressions_pass() {
    replay("differential", differential::run);
}

#[test]
fn the_load_regressions_pass() {
    replay("load", load::run);
}

#[test]
fn the_record_regressions_pass() {
    replay("record", record::run);
}

#[test]
fn the_run_generated_regressions_pass() {
    replay("run_generated", run_generated::run);
}

#[test]
fn the_scenario_regressions_pass() {
    replay("scenario", scenario::run);
}

#[test]
fn every_regression_input_is_handled() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/programs");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("fuzz/regressions/programs")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rpl"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "the corpus went missing: {files:?}");
    for path in files {
        let name = path.display().to_string();
        let src = std::fs::read_to_string(&path).expect("read");
        let Ok(compiled) = rpl::compile(&src, &name) else {
            continue;
        };
        let program = rpl::verify(compiled.module).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut l = Linker::new();
        l.allow_missing = true;
        let config = Config::default();
        let mut vm = Vm::new(program, l, config.clone()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let m = vm.module().clone();
        let plain: Vec<u32> = (1..m.events.len() as u32)
            .filter(|&e| {
                matches!(m.events[e as usize].source, EventSource::None)
                    && m.events[e as usize]
                        .outputs
                        .iter()
                        .all(|o| o.1 == rpl::Type::Int)
            })
            .collect();
        for tick in 0..300u64 {
            let mut inputs = TickInputs::default();
            if tick % 7 == 0 {
                for &e in &plain {
                    let n = m.events[e as usize].outputs.len();
                    inputs
                        .events
                        .push((rpl::EventId(e), vec![Value::Int(0); n]));
                }
            }
            for (s, def) in m.sensors.iter().enumerate() {
                if def.ty == rpl::Type::Int {
                    inputs
                        .sensors
                        .push((rpl::SensorId(s as u32), Value::Int((tick % 3) as i64)));
                }
            }
            let r = vm
                .tick(&inputs)
                .unwrap_or_else(|e| panic!("{name}: tick {tick}: {e}"));
            let s = r.stats;
            assert!(s.instructions <= config.budget, "{name}: {s:?}");
            assert!(
                s.bounded_instructions <= config.bounded_budget,
                "{name}: {s:?}"
            );
            let queued = r
                .records
                .iter()
                .filter(|x| matches!(&x.body, rpl::trace::Body::Event { .. }))
                .count();
            assert!(
                queued <= config.limits.queued_events + plain.len() + m.events.len(),
                "{name}: tick {tick}: {queued} occurrences"
            );
            let logged: usize = r
                .records
                .iter()
                .filter_map(|x| match &x.body {
                    rpl::trace::Body::Log { text, .. } => Some(text.len()),
                    _ => None,
                })
                .sum();
            assert!(
                logged <= config.limits.log_bytes,
                "{name}: {logged} bytes logged"
            );
        }
    }
}
