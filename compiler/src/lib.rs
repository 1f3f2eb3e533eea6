//! The RPL compiler front end.
//!
//! [`check`] runs the lexer, the parser and every static check on one source
//! file and returns the tree, the analysis and the diagnostics. Nothing here
//! panics on any input: every problem is a [`Diagnostic`] with a code and a
//! span.

pub mod ast;
pub mod codegen;
pub mod diagnostic;
pub mod lexer;
pub mod parser;
pub mod sema;
pub mod span;
mod suggest;

pub use diagnostic::{Code, Diagnostic, Severity};
pub use sema::Analysis;
pub use span::Span;

/// The result of checking one source file.
#[derive(Debug)]
pub struct Checked {
    pub program: ast::Program,
    pub analysis: Analysis,
    /// Errors and warnings, in source order.
    pub diagnostics: Vec<Diagnostic>,
    /// The compiled module, when there were no errors.
    pub module: Option<rpl_bytecode::Module>,
}

impl Checked {
    /// Whether there is at least one error (warnings do not count).
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }

    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.diagnostics.iter().filter(|d| d.is_error())
    }

    pub fn warnings(&self) -> impl Iterator<Item = &Diagnostic> {
        self.diagnostics.iter().filter(|d| !d.is_error())
    }
}

/// Lexes, parses and checks `source`, then generates its code if it is
/// clean, so that `rpl check` reports everything a build would.
///
/// Semantic checks run even after syntax errors, on what the parser
/// recovered, so one run reports as much as it can.
pub fn check(source: &str) -> Checked {
    check_named(source, "<source>")
}

/// [`check`], recording `source_name` in the module.
pub fn check_named(source: &str, source_name: &str) -> Checked {
    let (program, mut diagnostics) = parser::parse(source);
    let (analysis, sema_diags) = sema::analyse(&program);
    diagnostics.extend(sema_diags);
    let mut module = None;
    if !diagnostics.iter().any(Diagnostic::is_error) {
        match codegen::generate(&program, &analysis, source, source_name) {
            Ok(m) => module = Some(m),
            Err(errors) => diagnostics.extend(errors),
        }
    }
    diagnostics.sort_by_key(|d| (d.span.start, d.span.end));
    Checked {
        program,
        analysis,
        diagnostics,
        module,
    }
}

/// A compiled module with the warnings its source produced.
#[derive(Debug)]
pub struct Compiled {
    pub module: rpl_bytecode::Module,
    pub warnings: Vec<Diagnostic>,
}

/// Checks and compiles `source`; `source_name` is recorded in the module
/// for messages.
///
/// # Errors
/// Every diagnostic (errors and warnings) when there is at least one error.
pub fn compile(source: &str, source_name: &str) -> Result<Compiled, Vec<Diagnostic>> {
    let checked = check_named(source, source_name);
    match checked.module {
        Some(module) => Ok(Compiled {
            module,
            warnings: checked.diagnostics,
        }),
        None => Err(checked.diagnostics),
    }
}
