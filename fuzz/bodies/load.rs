//! Bytes through the loader and the verifier; a module that verifies runs
//! for a bounded number of ticks under a budget. Nothing may panic.

use rpl_vm::{Config, Linker, TickInputs, Vm};

/// The bytes with a valid header in front (magic, version, length and
/// checksum), so that mutations reach the decoder's sections and the
/// verifier instead of stopping at the checksum.
fn with_header(payload: &[u8]) -> Vec<u8> {
    let mut c = !0u32;
    for &b in payload {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    let mut out = b"RPLC".to_vec();
    out.extend_from_slice(&rpl_bytecode::encode::VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&(!c).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    load(data);
    if data.len() > 16 {
        load(&with_header(&data[16..]));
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
                    inputs.events.push((e, vec![]));
                }
            }
        }
        let Ok(report) = vm.tick(&inputs) else { return };
        assert!(report.stats.instructions <= 2_000);
    }
}
