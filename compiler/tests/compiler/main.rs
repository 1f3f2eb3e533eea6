//! The compiler's integration tests, one binary: each module is what was
//! its own file.
mod codegen_smoke;
mod disasm;
mod format_limits;
mod formatter;
mod internal_errors;
mod limits_e0014;
mod priority;
mod robustness;
#[path = "../../../tests/support/rpl_files.rs"]
mod rpl_files;
mod slips;
mod spec;
mod waits;
