//! RPL: a robot programming language based on reactive agents.
//!
//! This facade crate is the embedding API: [`check`] or [`compile`] a
//! source file, [`load`] a bytecode file, [`verify`] a module, link it
//! with a [`Linker`] and run it on an [`Instance`]. The scheduler and the
//! real-time runtime come with their own issues.
//!
//! ```
//! let checked = rpl::check("@Ping; $Pong { } #@Ping { join $Pong; }");
//! assert!(!checked.has_errors());
//! assert_eq!(checked.analysis.rules[0].level, 0);
//! ```

pub mod record;
pub mod runner;
pub mod runtime;
pub mod scenario;
pub mod timeline;

pub use rpl_bytecode::{decode as load, encode, Module, Type, Value};
pub use rpl_compiler::{
    check, compile, Analysis, Checked, Code, Compiled, Diagnostic, Severity, Span,
};
pub use rpl_vm::{
    verify, CallError, Fault, FaultKind, Instance, Limits, LinkError, Linker, Verified, VerifyError,
};

pub use rpl_vm::sched::trace;
pub use rpl_vm::{Config, TickInputs, TickReport, Vm};

/// The compiler crate, for tools that need the tree or the lexer.
pub use rpl_compiler as compiler;
