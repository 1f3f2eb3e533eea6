//! The `rpl` tool and its file formats end to end, one test binary (a
//! binary per file cost a link each, and CI's disk): each module is what
//! was its own file under `tests/`.

#[path = "../common/mod.rs"]
mod common;

mod cli_build;
mod cli_check;
mod cli_fmt;
mod cli_run;
mod conformance;
mod crate_graph;
mod data;
mod debug;
mod fast_forward;
mod fuzz_regressions;
mod highlight;
mod limits;
mod lsp;
mod modules;
mod programs;
mod python;
mod scenario;
mod timeline;
