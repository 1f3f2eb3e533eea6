//! Diagnostics: every error and warning the front end reports, each with a
//! stable code, a span, a message and usually a help line.
//!
//! `spec/diagnostics.md` documents every code with a failing example; a test
//! checks that each code listed in [`Code::ALL`] appears there and that every
//! example there produces its code.

use crate::span::Span;
use codespan_reporting::diagnostic as cs;
use codespan_reporting::files::SimpleFile;
use codespan_reporting::term::{self, termcolor::WriteColor};
use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// The program still compiles.
    Warning,
    /// The program does not compile.
    Error,
}

macro_rules! codes {
    ($( $variant:ident = $code:literal, $sev:ident, $title:literal; )*) => {
        /// A diagnostic's code. Codes are stable: tools and tests match on
        /// them, so a code is never reused for another meaning.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Code { $( #[doc = $title] $variant, )* }

        impl Code {
            /// Every code, in numeric order.
            pub const ALL: &'static [Code] = &[ $( Code::$variant, )* ];

            /// The code as printed: `E0200`, `W0501`.
            pub fn as_str(self) -> &'static str {
                match self { $( Code::$variant => $code, )* }
            }

            /// Whether this code is an error or a warning.
            pub fn severity(self) -> Severity {
                match self { $( Code::$variant => Severity::$sev, )* }
            }

            /// A short title, as in `spec/diagnostics.md`.
            pub fn title(self) -> &'static str {
                match self { $( Code::$variant => $title, )* }
            }

            /// The code for `text` (`"E0200"`), if there is one.
            pub fn parse(text: &str) -> Option<Code> {
                match text { $( $code => Some(Code::$variant), )* _ => None }
            }
        }
    };
}

codes! {
    // Lexical and syntax errors.
    UnexpectedChar = "E0001", Error, "unexpected character";
    UnterminatedString = "E0002", Error, "unterminated string";
    BadEscape = "E0003", Error, "unknown string escape";
    UnterminatedComment = "E0004", Error, "unterminated block comment";
    BadLiteral = "E0005", Error, "literal out of range";
    UnexpectedToken = "E0010", Error, "unexpected token";
    UnexpectedEof = "E0011", Error, "unexpected end of file";
    NestingTooDeep = "E0012", Error, "nesting too deep";
    SourceTooLarge = "E0013", Error, "source file too large";
    TooLarge = "E0014", Error, "body too large for the bytecode format";
    Internal = "E0015", Error, "internal compiler error";
    // Names.
    UnknownEvent = "E0100", Error, "unknown event";
    UnknownBehaviour = "E0101", Error, "unknown behaviour";
    UnknownName = "E0102", Error, "unknown name";
    UnknownFunction = "E0103", Error, "unknown function";
    UnknownResource = "E0104", Error, "unknown resource";
    UnknownType = "E0105", Error, "unknown type";
    Duplicate = "E0106", Error, "duplicate definition";
    SensorTypeConflict = "E0107", Error, "sensor declared with different types";
    NotAssignable = "E0108", Error, "cannot assign to this name";
    UntypedSensor = "E0109", Error, "sensor without a type";
    UnknownField = "E0110", Error, "unknown record field";
    UnknownVariant = "E0111", Error, "unknown enum variant";
    UnknownMethod = "E0112", Error, "unknown method";
    ImportFailed = "E0113", Error, "an import that cannot be followed";
    // Types.
    TypeMismatch = "E0200", Error, "mismatched types";
    BadOperands = "E0201", Error, "operator not defined on these types";
    MissingReturn = "E0202", Error, "function may end without returning a value";
    UnitValue = "E0203", Error, "a call that returns nothing used as a value";
    NotConstant = "E0204", Error, "global initializer is not a constant";
    NoOverload = "E0205", Error, "no overload of a native takes these arguments";
    ConstFault = "E0206", Error, "constant initializer faults";
    BadCapacity = "E0207", Error, "list capacity is not a constant from 1 to 65535";
    ListLiteral = "E0208", Error, "list literal without a list type, or past its capacity";
    NonExhaustive = "E0209", Error, "`match` does not cover every variant";
    RecordFields = "E0210", Error, "record literal with a missing or repeated field";
    BadMapKey = "E0211", Error, "a map key that is not an int, a string or an enum";
    MapCrossing = "E0212", Error, "a map where a value crosses to the host";
    // Arity.
    CallArity = "E0300", Error, "wrong number of arguments to a function";
    EventArity = "E0301", Error, "wrong number of event values";
    BehaviourArity = "E0302", Error, "wrong number of behaviour arguments";
    FormatString = "E0303", Error, "a format string that does not match its values";
    // Where a construct may appear, and real-time bounds.
    LoopInBounded = "E0400", Error, "loop in a detector, hook or rule";
    RecursionInBounded = "E0401", Error, "recursion reachable from a detector, hook or rule";
    FireOutsideDetector = "E0402", Error, "`fire` outside a detector";
    WaitOutsideBehaviour = "E0403", Error, "`wait` outside a behaviour";
    OpOutsideRule = "E0404", Error, "behaviour operation outside a rule";
    HandlerOutsideRule = "E0405", Error, "event handler outside a rule";
    AsyncOutsideBehaviour = "E0406", Error, "async extern called outside a behaviour body";
    WhenOutsideDetector = "E0407", Error, "`when` outside a detector";
    BreakOutsideLoop = "E0408", Error, "`break` or `continue` outside a loop";
    EmitInDetector = "E0409", Error, "`emit` in a detector or function";
    ReturnOutsideFn = "E0410", Error, "`return` with a value outside a function";
    EmitFault = "E0411", Error, "`emit` of the runtime's `@Fault`";
    WithinNotAsync = "E0412", Error, "`within` on a call that is not an async extern";
    DetectorWithoutInputs = "W0420", Warning, "detector with no input sensors";
    FireTwice = "W0421", Warning, "a detector run can reach a second `fire`";
    OverBoundedBudget = "W0422", Warning, "bounded code may pass the default budget per tick";
    // Priorities.
    PriorityCycle = "E0500", Error, "cycle in rule priorities";
    SelfRelation = "W0501", Warning, "rule names its own event in a relation";
    RelationWithoutRules = "W0502", Warning, "relation names an event no rule handles";
    AdoptedArguments = "W0503", Warning, "a behaviour with arguments joined by several rules";
    // Occurrence policies and instances.
    BadPolicy = "E0510", Error, "unknown or malformed occurrence policy";
    ParallelNested = "E0511", Error, "a rule with `parallel(n)` has nested handlers";
    BadInstances = "E0512", Error, "instance bound out of range";
    InstanceMisuse = "E0513", Error, "an instance named where there is none, or none named where one must be";
    // Declarations nothing uses (`unused.rs`).
    UnusedSensor = "W0600", Warning, "sensor never read";
    UnusedExtern = "W0601", Warning, "extern never called";
    UnusedResource = "W0602", Warning, "resource no behaviour uses";
    UnusedGlobal = "W0603", Warning, "global never read";
    UnusedFunction = "W0604", Warning, "function never called";
    NeverJoined = "W0605", Warning, "behaviour no rule joins";
    UnhandledEvent = "W0606", Warning, "event no rule handles";
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One finding, with where it is and what to do about it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// Its stable code (`E0200`).
    pub code: Code,
    /// Where, in bytes of the source.
    pub span: Span,
    /// What is wrong, in one sentence.
    pub message: String,
    /// Secondary places, each with a note ("first defined here").
    pub labels: Vec<(Span, String)>,
    /// How to fix it, when there is a likely fix.
    pub help: Option<String>,
    /// More context.
    pub notes: Vec<String>,
}

/// The code and the message, without the source (use
/// [`Diagnostic::render_plain`] for the excerpt).
impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}] {}", self.code, self.message)
    }
}

impl std::error::Error for Diagnostic {}

impl Diagnostic {
    /// A diagnostic of `code` (its severity comes from the code's row).
    pub fn error(code: Code, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            code,
            span,
            message: message.into(),
            labels: Vec::new(),
            help: None,
            notes: Vec::new(),
        }
    }

    /// Adds a secondary place with a note.
    pub fn with_label(mut self, span: Span, text: impl Into<String>) -> Diagnostic {
        self.labels.push((span, text.into()));
        self
    }

    /// Sets the help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Diagnostic {
        self.help = Some(help.into());
        self
    }

    /// Adds a note.
    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    /// Error or warning, from the code.
    pub fn severity(&self) -> Severity {
        self.code.severity()
    }

    /// Whether it stops compilation.
    pub fn is_error(&self) -> bool {
        self.severity() == Severity::Error
    }

    fn to_codespan(&self) -> cs::Diagnostic<()> {
        self.to_codespan_in(|s| ((), s.range()))
    }

    /// The codespan diagnostic, with each span mapped to its file.
    pub(crate) fn to_codespan_in<F: Copy>(
        &self,
        at: impl Fn(Span) -> (F, std::ops::Range<usize>),
    ) -> cs::Diagnostic<F> {
        let d = match self.severity() {
            Severity::Error => cs::Diagnostic::error(),
            Severity::Warning => cs::Diagnostic::warning(),
        };
        let (f, r) = at(self.span);
        let mut labels = vec![cs::Label::primary(f, r)];
        labels.extend(self.labels.iter().map(|(s, t)| {
            let (f, r) = at(*s);
            cs::Label::secondary(f, r).with_message(t)
        }));
        let mut notes = Vec::new();
        if let Some(h) = &self.help {
            notes.push(format!("help: {h}"));
        }
        notes.extend(self.notes.iter().map(|n| format!("note: {n}")));
        d.with_code(self.code.as_str())
            .with_message(&self.message)
            .with_labels(labels)
            .with_notes(notes)
    }

    /// Writes the diagnostic as rustc does: header, `file:line:col`, the
    /// source excerpt with a caret, then help and notes. Colour follows the
    /// writer.
    pub fn render(
        &self,
        file: &str,
        source: &str,
        out: &mut dyn WriteColor,
    ) -> std::io::Result<()> {
        render_all(std::slice::from_ref(self), file, source, out)
    }

    /// The rendered text without colour.
    pub fn render_plain(&self, file: &str, source: &str) -> String {
        let files = SimpleFile::new(file, source);
        let config = term::Config::default();
        term::emit_into_string(&config, &files, &self.to_codespan()).unwrap_or_else(|e| {
            format!(
                "{}[{}]: {} ({e})\n",
                self.severity_word(),
                self.code,
                self.message
            )
        })
    }

    fn severity_word(&self) -> &'static str {
        match self.severity() {
            Severity::Error => "error",
            Severity::Warning => "warning",
        }
    }
}

/// The most diagnostics [`render_all`] shows for one file; the rest are
/// counted in a last line. Thousands of errors help nobody, and each one
/// prints its source line.
pub const MAX_SHOWN: usize = 100;

/// Writes `diags` for one file, at most [`MAX_SHOWN`] of them, then a line
/// saying how many more there were. The file's line index is built once,
/// so the cost is linear in the diagnostics shown.
pub fn render_all(
    diags: &[Diagnostic],
    file: &str,
    source: &str,
    out: &mut dyn WriteColor,
) -> std::io::Result<()> {
    let files = SimpleFile::new(file, source);
    let config = term::Config::default();
    for d in diags.iter().take(MAX_SHOWN) {
        term::emit_to_write_style(out, &config, &files, &d.to_codespan())
            .map_err(std::io::Error::other)?;
    }
    not_shown(diags, out)
}

/// Byte offsets to line and column, with the line starts found once.
/// The line that says how many diagnostics past [`MAX_SHOWN`] were left
/// out.
pub(crate) fn not_shown(diags: &[Diagnostic], out: &mut dyn WriteColor) -> std::io::Result<()> {
    if let Some(rest) = diags.get(MAX_SHOWN..).filter(|r| !r.is_empty()) {
        let errors = rest.iter().filter(|d| d.is_error()).count();
        writeln!(
            out,
            "… and {} more ({errors} errors, {} warnings) not shown",
            rest.len(),
            rest.len() - errors
        )?;
    }
    Ok(())
}

pub struct LineIndex<'a> {
    source: &'a str,
    starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    /// The line starts of `source`.
    pub fn new(source: &'a str) -> LineIndex<'a> {
        let mut starts = vec![0];
        starts.extend(source.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { source, starts }
    }

    /// 1-based line and column (in characters) of byte `offset`.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.source.len());
        let line = self.starts.partition_point(|&s| s <= offset);
        let start = self.starts[line - 1];
        let col = self
            .source
            .get(start..offset)
            .map_or(0, |t| t.chars().count())
            + 1;
        (line, col)
    }

    /// The span of 1-based `line`, without its line break (empty past the
    /// end).
    pub fn line_span(&self, line: usize) -> Span {
        let n = self.source.len();
        let start = line
            .checked_sub(1)
            .and_then(|i| self.starts.get(i))
            .copied()
            .unwrap_or(n);
        let end = self.starts.get(line).map_or(n, |&e| e - 1).max(start);
        let text = &self.source[start..end];
        let indent = text.len() - text.trim_start().len();
        Span::new(start + indent, start + text.trim_end().len().max(indent))
    }
}

/// 1-based line and column (in characters) of byte `offset` in `source`.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = source.get(..offset).unwrap_or(source);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_parse_back() {
        for (i, c) in Code::ALL.iter().enumerate() {
            assert_eq!(Code::parse(c.as_str()), Some(*c));
            for d in &Code::ALL[i + 1..] {
                assert_ne!(c.as_str(), d.as_str());
            }
            let first = c.as_str().as_bytes()[0];
            assert_eq!(first == b'W', c.severity() == Severity::Warning, "{c}");
        }
    }

    #[test]
    fn renders_like_rustc() {
        let src = "var x: int = true;\n";
        let d = Diagnostic::error(
            Code::TypeMismatch,
            Span::new(13, 17),
            "expected `int`, found `bool`",
        )
        .with_help("write an integer");
        let text = d.render_plain("demo.rpl", src);
        assert!(
            text.starts_with("error[E0200]: expected `int`, found `bool`"),
            "{text}"
        );
        assert!(text.contains("demo.rpl:1:14"), "{text}");
        assert!(text.contains("^^^^"), "{text}");
        assert!(text.contains("help: write an integer"), "{text}");
    }

    #[test]
    fn the_line_index_agrees_with_line_col() {
        let src = "ab\ncé d\n\nxyz";
        let ix = LineIndex::new(src);
        for off in 0..=src.len() + 2 {
            if src.is_char_boundary(off.min(src.len())) {
                assert_eq!(ix.line_col(off), line_col(src, off), "offset {off}");
            }
        }
    }

    #[test]
    fn line_col_counts_characters() {
        assert_eq!(line_col("ab\ncé d", 7), (2, 4));
        assert_eq!(line_col("x", 99), (1, 2));
    }
}
