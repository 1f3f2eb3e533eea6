//! The `load` fuzz target: the input goes to `bodies/load.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/load/`.
#![no_main]

#[path = "../bodies/load.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
