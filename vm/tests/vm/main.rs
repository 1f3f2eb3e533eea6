//! The VM's integration tests, one binary (a binary per file cost a link
//! each, and CI's disk): each module is what was its own file.
#[path = "../common/mod.rs"]
mod common;
#[path = "../../../tests/support/rpl_files.rs"]
mod rpl_files;

mod api_misuse;
mod arbitration;
mod asm;
mod deadlines;
mod detectors;
mod dispatch_order;
mod embedding;
mod folding;
mod fork;
mod generated;
mod idle;
mod instances;
mod instructions;
mod loop_constants;
mod mutated;
mod probe;
mod programs;
mod scheduling;
mod trace_sink;
mod verifier;
mod windows;
mod work;
