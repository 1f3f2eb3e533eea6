//! Bytes through the loader and the verifier; a module that verifies runs
//! for a bounded number of ticks under a budget. Nothing may panic.

use rpl_vm::{Config, Linker, TickInputs, Vm};

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    load(data);
    if data.len() > 16 {
        load(&rpl_bytecode::encode::frame(&data[16..]));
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
        let Ok(report) = vm.tick(&inputs) else { return };
        assert!(report.stats.instructions <= 2_000);
    }
}
