//! The `run_generated` fuzz target: the input goes to `bodies/run_generated.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/run_generated/`.
#![no_main]

#[path = "../bodies/run_generated.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
