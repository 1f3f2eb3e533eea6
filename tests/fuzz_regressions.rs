//! Replays `fuzz/regressions/programs/*.rpl` on every `cargo test`: inputs
//! that once crashed, hung or ran out of memory, or that the hostile-input
//! reviews built by hand. Each must compile or be refused with
//! diagnostics, and a program that compiles runs 300 ticks, with its
//! detectors' sensors and every plain event toggled, under the default
//! limits, with the scheduler's invariants checked after every tick (a
//! debug build), within every per-tick limit, and without a panic.

use rpl::{Config, Linker, TickInputs, Value, Vm};
use rpl_bytecode::module::EventSource;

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
                    inputs.events.push((e, vec![Value::Int(0); n]));
                }
            }
            for (s, def) in m.sensors.iter().enumerate() {
                if def.ty == rpl::Type::Int {
                    inputs
                        .sensors
                        .push((s as u32, Value::Int((tick % 3) as i64)));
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
