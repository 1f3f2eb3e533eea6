//! The RPL compiler front end.
//!
//! [`check`] runs the lexer, the parser and every static check on one source
//! file and returns the tree, the analysis and the diagnostics. Nothing here
//! panics on any input: every problem is a [`Diagnostic`] with a code and a
//! span.

#![forbid(unsafe_code)]

pub mod ast;
pub mod codegen;
pub mod diagnostic;
mod format;
pub mod formatter;
pub mod lexer;
pub mod parser;
pub mod sema;
pub mod sources;
pub mod span;
mod suggest;
mod unused;

pub use diagnostic::{Code, Diagnostic, Severity};
pub use sema::Analysis;
pub use span::Span;

/// The result of checking one source file.
#[derive(Debug)]
pub struct Checked {
    /// The syntax tree, with what sema annotated on it.
    pub program: ast::Program,
    /// What sema found: symbols, rules, bounds.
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

    /// The errors, in source order.
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.diagnostics.iter().filter(|d| d.is_error())
    }

    /// The warnings, in source order.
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
    check_sources(&sources::Sources::single(source_name, source), Vec::new())
}

/// Checks a program of several files ([`sources::Sources::load`]), with the
/// loader's own diagnostics (imports it could not read). Spans are in the
/// joined text; [`sources::Sources::local`] maps them to their file.
pub fn check_sources(sources: &sources::Sources, load_diags: Vec<Diagnostic>) -> Checked {
    let source = sources.text();
    let source_name = sources.main_name();
    let (program, mut diagnostics) = parser::parse_parts(source, &sources.parts());
    diagnostics.extend(load_diags);
    if !sources.resolved() {
        for item in &program.items {
            if let ast::Item::Import(i) = item {
                diagnostics.push(
                    Diagnostic::error(
                        Code::ImportFailed,
                        i.path_span,
                        "an import is followed only when the program is read from its file",
                    )
                    .with_help("check or build the program from its path: `rpl check main.rpl`"),
                );
            }
        }
    }
    let (analysis, sema_diags) = sema::analyse(&program);
    let syntax: Vec<Span> = diagnostics
        .iter()
        .filter(|d| matches!(d.code, Code::UnexpectedToken | Code::UnexpectedEof))
        .map(|d| d.span)
        .collect();
    let broken = broken_names(source, &syntax);
    diagnostics.extend(
        sema_diags
            .into_iter()
            .filter(|d| !follows_syntax_error(d, source, &syntax, &broken))
            .filter(|d| !parser::touches_unread(d.span, &program.unread)),
    );
    drop_cascades(&mut diagnostics, source);
    let mut module = None;
    if !diagnostics.iter().any(Diagnostic::is_error) {
        match codegen::generate(&program, &analysis, source, source_name) {
            // Past the format's limits an index would not fit its operand:
            // the program is refused here, so `rpl check`, `rpl build` and
            // the loader agree (a module that passes would load).
            Ok(mut m) => match format_limits(&m, &analysis) {
                Ok(()) => {
                    diagnostics.extend(over_budget(&m, source));
                    diagnostics.extend(unused::unused(&m, &analysis));
                    // Lines in the module are lines of the joined text; the
                    // file table maps them back for fault messages.
                    if sources.files().len() > 1 {
                        m.files = sources
                            .files()
                            .iter()
                            .map(|f| (f.name.clone(), f.first_line))
                            .collect();
                    }
                    module = Some(m);
                }
                Err(d) => diagnostics.push(d),
            },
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

/// Whether `d` only follows from a syntax error, so that saying it would
/// be noise: it lies inside the error's span (`ec` of `1sec`), or it is
/// an unknown name whose declaration failed to parse (`fan` after
/// `extern fn fan(on: bool)`).
fn follows_syntax_error(d: &Diagnostic, source: &str, syntax: &[Span], broken: &[&str]) -> bool {
    let inside = syntax
        .iter()
        .any(|s| s.start <= d.span.start && d.span.end <= s.end.max(s.start + 1));
    let named = source
        .get(d.span.start as usize..d.span.end as usize)
        .unwrap_or("");
    inside
        || (d.is_error()
            && broken.contains(&named)
            && named.chars().all(|c| c.is_alphanumeric() || c == '_'))
}

/// The names of the `fn` items (functions and externs) whose header a
/// syntax error is in: they were not declared, so uses of them are not
/// news.
fn broken_names<'s>(source: &'s str, syntax: &[Span]) -> Vec<&'s str> {
    let mut out = Vec::new();
    for s in syntax {
        let before = source.get(..s.start as usize).unwrap_or("");
        // The item's header: from its `fn` to the error, with no body or
        // end of item between.
        let Some(f) = before.rfind("fn ") else {
            continue;
        };
        let header = &before[f + 3..];
        if header.contains(['{', '}', ';']) {
            continue;
        }
        let name: &str = header
            .trim_start()
            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
            .next()
            .unwrap_or("");
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

/// Keeps the first syntax error of each line: the parser's recovery
/// makes a second one on the same line out of the first. Known slips
/// (`mistake` in the parser: a message that is not "unexpected …") are
/// each their own and stay.
fn drop_cascades(diags: &mut Vec<Diagnostic>, source: &str) {
    let line = |at: usize| source.get(..at).map_or(0, |b| b.matches('\n').count());
    diags.sort_by_key(|d| (d.span.start, d.span.end));
    let mut last_line = None;
    diags.retain(|d| {
        if !matches!(d.code, Code::UnexpectedToken | Code::UnexpectedEof) {
            return true;
        }
        let l = line(d.span.start as usize);
        let keep = last_line != Some(l) || !d.message.starts_with("unexpected ");
        last_line = Some(l);
        keep
    });
}

/// Checks `m` against the bytecode format's limits, as an `E0014` at the
/// declaration that goes past them.
fn format_limits(m: &rpl_bytecode::Module, analysis: &sema::Analysis) -> Result<(), Diagnostic> {
    use rpl_bytecode::limits::{Place, Table};
    if let Err(e) = rpl_bytecode::limits::check(m) {
        let s = &analysis.symbols;
        let span = match e.at {
            Place::Table(Table::Events, i) | Place::Event(i) => s.events.get(i).map(|x| x.span),
            Place::Table(Table::Behaviours, i) | Place::Behaviour(i) => {
                s.behaviours.get(i).map(|x| x.span)
            }
            Place::Table(Table::Sensors, i) | Place::Sensor(i) => s.sensors.get(i).map(|x| x.span),
            Place::Table(Table::Globals, i) | Place::Global(i) => s.globals.get(i).map(|x| x.span),
            Place::Table(Table::Externs, i) | Place::Extern(i) => s.externs.get(i).map(|x| x.span),
            Place::Func(i) | Place::Table(Table::Funcs, i) => s
                .fns
                .iter()
                .find(|f| m.funcs.get(i).is_some_and(|g| g.name == f.name))
                .map(|f| f.span)
                // Past the limit the module's function may be a rule's
                // handler or a detector: point at the first declared
                // function past it, not at 1:1.
                .or_else(|| {
                    s.fns
                        .get(i.min(s.fns.len().saturating_sub(1)))
                        .map(|f| f.span)
                }),
            // A type too deep: the first declared type at or past it (a
            // list type has no declaration of its own).
            Place::Type(i) => {
                let table = s.types.borrow();
                let depths = rpl_bytecode::limits::type_depths(&m.types).unwrap_or_default();
                (i..m.types.len())
                    .filter(|&j| {
                        depths
                            .get(j)
                            .is_some_and(|&d| d > rpl_bytecode::limits::MAX_TYPE_DEPTH)
                    })
                    .find_map(|j| table.span_of(j))
            }
            _ => None,
        };
        return Err(Diagnostic::error(
            crate::diagnostic::Code::TooLarge,
            span.unwrap_or_default(),
            e.to_string(),
        ));
    }
    let bytes = rpl_bytecode::encode(m).len();
    if bytes > rpl_bytecode::limits::MAX_MODULE_BYTES {
        return Err(Diagnostic::error(
            crate::diagnostic::Code::TooLarge,
            crate::span::Span::default(),
            format!(
                "the module would be {bytes} bytes, over the bytecode format's limit of {}",
                rpl_bytecode::limits::MAX_MODULE_BYTES
            ),
        ));
    }
    Ok(())
}

/// `W0422` for each detector, handler or hook whose static bound passes
/// the default bounded-code budget per tick: if it runs that far, it
/// faults. Shown at the first line of its code.
fn over_budget(m: &rpl_bytecode::Module, source: &str) -> Vec<Diagnostic> {
    use rpl_bytecode::bound::DEFAULT_BOUNDED_BUDGET;
    use rpl_bytecode::module::FuncKind;
    let index = diagnostic::LineIndex::new(source);
    m.funcs
        .iter()
        .filter(|f| matches!(f.kind, FuncKind::Detector | FuncKind::Handler | FuncKind::Hook))
        .filter(|f| u64::from(f.bound) > DEFAULT_BOUNDED_BUDGET)
        .map(|f| {
            let span = f
                .line_at(0)
                .map(|l| index.line_span(l as usize))
                .unwrap_or_default();
            Diagnostic::error(
                diagnostic::Code::OverBoundedBudget,
                span,
                format!(
                    "`{}` may run {} instructions in one tick, over the default bounded-code budget of {DEFAULT_BOUNDED_BUDGET}: if it does, it faults",
                    f.name, f.bound
                ),
            )
            .with_help("shorten the work done per event, or raise `bounded_budget` where the tick allows it")
        })
        .collect()
}

/// A compiled module with the warnings its source produced.
#[derive(Debug)]
pub struct Compiled {
    /// The module.
    pub module: rpl_bytecode::Module,
    /// The source's warnings.
    pub warnings: Vec<Diagnostic>,
}

/// Checks and compiles `source`; `source_name` is recorded in the module
/// for messages.
///
/// # Errors
/// Every diagnostic (errors and warnings) when there is at least one error.
pub fn compile(source: &str, source_name: &str) -> Result<Compiled, Vec<Diagnostic>> {
    compiled(check_named(source, source_name))
}

/// [`compile`] of a program of several files (see [`check_sources`]).
///
/// # Errors
/// As [`compile`].
pub fn compile_sources(
    sources: &sources::Sources,
    load_diags: Vec<Diagnostic>,
) -> Result<Compiled, Vec<Diagnostic>> {
    compiled(check_sources(sources, load_diags))
}

fn compiled(checked: Checked) -> Result<Compiled, Vec<Diagnostic>> {
    match checked.module {
        Some(module) => Ok(Compiled {
            module,
            warnings: checked.diagnostics,
        }),
        None => Err(checked.diagnostics),
    }
}
