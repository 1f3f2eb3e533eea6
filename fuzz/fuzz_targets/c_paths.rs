//! The `c_paths` fuzz target: the input goes to `bodies/c_paths.rs`, which
//! `tests/cli/fuzz_regressions.rs` also runs on `fuzz/regressions/c_paths/`.
#![no_main]

#[path = "../bodies/c_paths.rs"]
mod body;

libfuzzer_sys::fuzz_target!(|data: &[u8]| body::run(data));
