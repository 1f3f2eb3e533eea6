//! The bridge's integration tests, one binary: each module is what was its
//! own file.
#[path = "../common/mod.rs"]
mod common;

mod binding;
mod endpoints;
mod inprocess;
