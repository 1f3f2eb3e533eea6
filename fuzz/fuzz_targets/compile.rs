//! The `compile` fuzz target: the input goes to `bodies/compile.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/compile/`.
#![no_main]

#[path = "../bodies/compile.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
