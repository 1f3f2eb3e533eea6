//! RPL: a robot programming language based on reactive agents.
//!
//! This facade crate is the embedding API. For now it exposes the front end:
//! [`check`] a source file and read its [`Diagnostic`]s and priority
//! levels. The bytecode, VM and runtime come with their own issues.
//!
//! ```
//! let checked = rpl::check("@Ping; $Pong { } #@Ping { join $Pong; }");
//! assert!(!checked.has_errors());
//! assert_eq!(checked.analysis.rules[0].level, 0);
//! ```

pub use rpl_compiler::{check, Analysis, Checked, Code, Diagnostic, Severity, Span};

/// The compiler crate, for tools that need the tree or the lexer.
pub use rpl_compiler as compiler;
