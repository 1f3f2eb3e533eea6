//! The `scenario` fuzz target: the input goes to `bodies/scenario.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/scenario/`.
#![no_main]

#[path = "../bodies/scenario.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
