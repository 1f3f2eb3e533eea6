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

/// Lexes, parses and checks `source`.
///
/// Semantic checks run even after syntax errors, on what the parser
/// recovered, so one run reports as much as it can.
pub fn check(source: &str) -> Checked {
    let (program, mut diagnostics) = parser::parse(source);
    let (analysis, sema_diags) = sema::analyse(&program);
    diagnostics.extend(sema_diags);
    diagnostics.sort_by_key(|d| (d.span.start, d.span.end));
    Checked {
        program,
        analysis,
        diagnostics,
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
    let checked = check(source);
    if checked.has_errors() {
        return Err(checked.diagnostics);
    }
    match codegen::generate(&checked.program, &checked.analysis, source, source_name) {
        Ok(module) => Ok(Compiled {
            module,
            warnings: checked.diagnostics,
        }),
        Err(mut errors) => {
            errors.extend(checked.diagnostics);
            errors.sort_by_key(|d| (d.span.start, d.span.end));
            Err(errors)
        }
    }
}
