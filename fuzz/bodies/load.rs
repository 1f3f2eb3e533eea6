//! Bytes through the loader and the verifier; a module that verifies runs
//! for a bounded number of ticks under a budget, and forks (a debugger's
//! checkpoint) run on as it does. Nothing may panic.

use rpl_vm::{Config, Linker, TickInputs, Vm};

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    load(data);
    if data.len() > 16 {
        load(&rpl_bytecode::encode::frame(&data[16..]));
        // With the debug section's flag: the payload's tail is read as
        // locals, which the verifier checks.
        load(&rpl_bytecode::encode::frame_with(
            &data[16..],
            rpl_bytecode::encode::FLAG_DEBUG,
        ));
    }
}

fn load(data: &[u8]) {
    let Ok(module) = rpl_bytecode::decode(data) else {
        return;
    };
    let Ok(program) = rpl_vm::verify(module) else {
        return;
    };
    let mut linker = Linker::new();
    linker.allow_missing = true;
    let config = Config {
        budget: 2_000,
        slice: 500,
        ..Config::default()
    };
    let Ok(mut vm) = Vm::new(program, linker, config) else {
        return;
    };
    let events: Vec<u32> = (0..vm.module().events.len() as u32).collect();
    let mut forked: Option<Vm> = None;
    for t in 0..20u64 {
        let mut inputs = TickInputs::default();
        // Inject every event that carries no values, on every third tick.
        if t % 3 == 0 {
            for &e in &events {
                if vm.module().events[e as usize].outputs.is_empty() {
                    inputs.events.push((rpl::EventId(e), vec![]));
                }
            }
        }
        if t == 5 {
            let mut l = Linker::new();
            l.allow_missing = true;
            forked = vm.fork(l).ok();
        }
        let m = vm.module().clone();
        let Ok(report) = vm.tick(&inputs) else { return };
        assert!(report.stats.instructions <= 2_000);
        let want: Vec<String> = report.records.iter().map(|r| r.to_json(&m)).collect();
        if let Some(f) = forked.as_mut() {
            let got = f
                .tick(&inputs)
                .expect("a fork takes what its original took");
            let got: Vec<String> = got.records.iter().map(|r| r.to_json(&m)).collect();
            assert_eq!(got, want, "a fork diverged at tick {t}");
        }
    }
}
