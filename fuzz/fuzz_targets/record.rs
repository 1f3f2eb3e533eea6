//! The `record` fuzz target: the input goes to `bodies/record.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/record/`.
#![no_main]

#[path = "../bodies/record.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
