//! The `differential` fuzz target: the input goes to `bodies/differential.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/differential/`.
#![no_main]

#[path = "../bodies/differential.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
