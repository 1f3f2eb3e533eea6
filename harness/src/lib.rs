//! RPL's test harness: what `rpl run`, `rpl test`, `rpl replay` and
//! `rpl timeline` share, and what tests drive programs with.
//!
//! - [`scenario`]: the scenario format (TOML), read into inputs per tick;
//! - [`runner`]: a program run on a scenario, tick by tick;
//! - [`record`]: a run's inputs and trace, written and replayed;
//! - [`expect`]: `.expect` files, checked against a run's trace;
//! - [`timeline`]: a trace drawn as an HTML or SVG timeline;
//! - [`toml_file`]: what the TOML files share (with the bridge's binding
//!   files): errors with file, line and key.
#![forbid(unsafe_code)]

pub mod expect;
pub mod record;
pub mod runner;
pub mod scenario;
pub mod timeline;
pub mod toml_file;
