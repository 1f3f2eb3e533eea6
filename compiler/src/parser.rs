//! The parser: tokens to [`Program`], with syntax errors translated into
//! diagnostics in one place ([`syntax_error`]).

use crate::ast::Program;
use crate::ast::{BinaryOp, Expr, ExprKind, FieldInit, Ident, UnaryOp};
use crate::diagnostic::{Code, Diagnostic};
use crate::lexer::{LexError, LexErrorKind, Lexer, Token};
use crate::span::Span;
use lalrpop_util::{lalrpop_mod, ErrorRecovery, ParseError};

lalrpop_mod!(
    #[allow(clippy::all, clippy::pedantic, unused_parens, unused_imports)]
    grammar
);

/// The largest source the front end accepts, so that every span fits u32.
pub const MAX_SOURCE_BYTES: usize = 64 << 20;

/// The deepest nesting of blocks and parentheses accepted. The generated
/// LR parser keeps its own stack, but later passes recurse on the tree.
pub const MAX_NESTING: usize = 256;

/// The deepest expression tree accepted (`a + a + … + a` nests on the left
/// without any brackets, so the bracket check alone does not bound it).
pub const MAX_EXPR_DEPTH: u32 = 512;

/// What the grammar's actions write to besides the tree.
#[derive(Default)]
pub(crate) struct ParseState {
    pub recovered: Vec<ErrorRecovery<usize, Token, LexError>>,
    pub diags: Vec<Diagnostic>,
}

impl ParseState {
    /// `kind` as an expression over `children`, or an error expression if
    /// that would nest deeper than [`MAX_EXPR_DEPTH`].
    fn node(&mut self, kind: ExprKind, children_depth: u32, l: usize, r: usize) -> Expr {
        let span = Span::new(l, r);
        let depth = children_depth + 1;
        if depth > MAX_EXPR_DEPTH {
            // Report once per too-deep tree: its children are error nodes.
            if children_depth <= MAX_EXPR_DEPTH {
                self.diags.push(
                    Diagnostic::error(
                        Code::NestingTooDeep,
                        span,
                        format!("expression nests deeper than {MAX_EXPR_DEPTH} levels"),
                    )
                    .with_help("split it with `let`"),
                );
            }
            let mut e = Expr::new(ExprKind::Error, span);
            e.depth = depth;
            return e;
        }
        let mut e = Expr::new(kind, span);
        e.depth = depth;
        e
    }

    pub fn binary(&mut self, op: BinaryOp, a: Expr, b: Expr, l: usize, r: usize) -> Expr {
        let d = a.depth.max(b.depth);
        self.node(ExprKind::Binary(op, Box::new(a), Box::new(b)), d, l, r)
    }

    pub fn unary(&mut self, op: UnaryOp, a: Expr, l: usize, r: usize) -> Expr {
        let d = a.depth;
        self.node(ExprKind::Unary(op, Box::new(a)), d, l, r)
    }

    /// `wait until c or d;`: a wait with a deadline `d` of active time
    /// after it begins (the deadline's clock stops while the behaviour is
    /// held, as a `wait`'s and a `within`'s do), lowered to `{ let __left
    /// = d; wait until c || __left <= 0s, after each tick __left -=
    /// period(); }` (an `if true` block, folded away by codegen). After it,
    /// `c` says which happened.
    pub fn wait_until_or(&mut self, c: Expr, d: Expr, l: usize, r: usize) -> crate::ast::StmtKind {
        use crate::ast::{Block, Stmt, StmtKind};
        let span = Span::new(l, r);
        let ident = |n: &str| Ident {
            name: n.to_owned(),
            span,
        };
        let left = "__left";
        let name = |st: &mut ParseState| {
            let _ = st;
            Expr::new(ExprKind::Name(ident(left), Default::default()), span)
        };
        // Typed, and spanned at `d`: a deadline that is not a duration is
        // one error, there (the `let`'s annotation).
        let init = d;
        let late = {
            let n = name(self);
            let zero = Expr::new(ExprKind::Duration(0), span);
            self.binary(BinaryOp::Le, n, zero, l, r)
        };
        let cond = self.binary(BinaryOp::Or, c, late, l, r);
        let each = {
            let period = self.call(ident("period"), Vec::new(), l, r);
            Stmt {
                kind: StmtKind::Assign {
                    target: name(self),
                    op: crate::ast::AssignOp::Sub,
                    value: period,
                },
                span,
            }
        };
        let stmts = vec![
            Stmt {
                kind: StmtKind::Let {
                    name: ident(left),
                    ty: Some(crate::ast::TypeExpr::Named(ident("duration"))),
                    init,
                    local: Default::default(),
                },
                span,
            },
            Stmt {
                kind: StmtKind::WaitUntil(cond, Some(Box::new(each))),
                span,
            },
        ];
        StmtKind::If {
            arms: vec![(Expr::new(ExprKind::Bool(true), span), Block { stmts, span })],
            els: None,
        }
    }

    /// `e.name(args)`, `e.name`, `e[i]`, `Name { fields }`, `[items]`.
    pub fn field(&mut self, e: Expr, f: Ident, l: usize, r: usize) -> Expr {
        let d = e.depth;
        self.node(ExprKind::Field(Box::new(e), f, Default::default()), d, l, r)
    }

    pub fn index(&mut self, e: Expr, i: Expr, l: usize, r: usize) -> Expr {
        let d = e.depth.max(i.depth);
        self.node(ExprKind::Index(Box::new(e), Box::new(i)), d, l, r)
    }

    pub fn method(&mut self, e: Expr, m: Ident, args: Vec<Expr>, l: usize, r: usize) -> Expr {
        let d = args.iter().map(|a| a.depth).max().unwrap_or(0).max(e.depth);
        self.node(
            ExprKind::Method(Box::new(e), m, args, Default::default()),
            d,
            l,
            r,
        )
    }

    pub fn record(&mut self, name: Ident, fields: Vec<FieldInit>, l: usize, r: usize) -> Expr {
        let d = fields.iter().map(|f| f.value.depth).max().unwrap_or(0);
        self.node(ExprKind::Record(name, fields), d, l, r)
    }

    pub fn within(
        &mut self,
        call: Expr,
        deadline: Expr,
        fallback: Option<Expr>,
        l: usize,
        r: usize,
    ) -> Expr {
        let d = call
            .depth
            .max(deadline.depth)
            .max(fallback.as_ref().map_or(0, |f| f.depth));
        let kind = ExprKind::Within {
            call: Box::new(call),
            deadline: Box::new(deadline),
            fallback: fallback.map(Box::new),
        };
        self.node(kind, d, l, r)
    }

    pub fn list(&mut self, items: Vec<Expr>, l: usize, r: usize) -> Expr {
        let d = items.iter().map(|a| a.depth).max().unwrap_or(0);
        self.node(ExprKind::List(items), d, l, r)
    }

    pub fn call(&mut self, callee: Ident, args: Vec<Expr>, l: usize, r: usize) -> Expr {
        if callee.name == crate::format::NAME {
            return crate::format::lower(self, callee, args, l, r);
        }
        let d = args.iter().map(|a| a.depth).max().unwrap_or(0);
        self.node(ExprKind::Call(callee, args, Default::default()), d, l, r)
    }
}

impl crate::format::Build for ParseState {
    fn call(&mut self, callee: Ident, args: Vec<Expr>, l: usize, r: usize) -> Expr {
        ParseState::call(self, callee, args, l, r)
    }

    fn binary(&mut self, op: BinaryOp, a: Expr, b: Expr, l: usize, r: usize) -> Expr {
        ParseState::binary(self, op, a, b, l, r)
    }

    fn diagnose(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }
}

/// Parses `source`, recovering from syntax errors. The program holds what
/// could be read; the diagnostics say what could not.
pub fn parse(source: &str) -> (Program, Vec<Diagnostic>) {
    parse_parts(source, &[(0, source.len())])
}

/// Parses the joined text of several files (`crate::sources`), each file
/// lexed on its own so that an unterminated comment or string ends with its
/// file; `parts` are the files' byte ranges.
pub fn parse_parts(source: &str, parts: &[(usize, usize)]) -> (Program, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    if source.len() > MAX_SOURCE_BYTES {
        diags.push(Diagnostic::error(
            Code::SourceTooLarge,
            Span::new(0, 0),
            format!(
                "source file is {} bytes; the limit is {MAX_SOURCE_BYTES}",
                source.len()
            ),
        ));
        return (Program::default(), diags);
    }
    let mut lexers: Vec<Lexer> = parts
        .iter()
        .map(|&(s, e)| Lexer::at(&source[s..e], MAX_NESTING, s))
        .collect();
    let mut state = ParseState::default();
    let tokens = lexers.iter_mut().flat_map(|l| l.by_ref());
    let result = grammar::ProgramParser::new().parse(&mut state, tokens);
    let unread: Vec<Span> = lexers
        .iter()
        .flat_map(|l| l.too_deep.iter().copied())
        .collect();
    for g in &unread {
        diags.push(
            Diagnostic::error(
                Code::NestingTooDeep,
                Span::new(g.start as usize, g.start as usize + 1),
                format!("nesting deeper than {MAX_NESTING} levels"),
            )
            .with_note("what is inside this bracket was not read")
            .with_help("split the code into functions"),
        );
    }
    for e in lexers.iter().flat_map(|l| &l.errors) {
        diags.push(lex_error(e));
    }
    let mut program = match result {
        Ok(p) => p,
        Err(e) => {
            diags.push(syntax_error(e, source));
            Program::default()
        }
    };
    for ErrorRecovery { error, .. } in state.recovered {
        diags.push(syntax_error(error, source));
    }
    diags.extend(state.diags);
    diags.retain(|d| d.code == Code::NestingTooDeep || !touches_unread(d.span, &unread));
    diags.sort_by_key(|d| d.span.start);
    program.unread = unread;
    (program, diags)
}

/// Whether `span` overlaps one of the groups not read: what is said there
/// would be about the stand-in.
pub(crate) fn touches_unread(span: Span, unread: &[Span]) -> bool {
    unread
        .iter()
        .any(|g| span.start < g.end && g.start < span.end.max(span.start + 1))
}

fn lex_error(e: &LexError) -> Diagnostic {
    let (code, msg, help) = match e.kind {
        LexErrorKind::UnexpectedChar => (Code::UnexpectedChar, "unexpected character", None),
        LexErrorKind::UnterminatedString => (
            Code::UnterminatedString,
            "unterminated string literal",
            Some("close the string with `\"` on the same line"),
        ),
        LexErrorKind::BadEscape => (
            Code::BadEscape,
            "unknown escape in string literal",
            Some("the escapes are \\n \\t \\r \\0 \\\\ \\\" and \\u{hex}"),
        ),
        LexErrorKind::UnterminatedComment => (
            Code::UnterminatedComment,
            "unterminated block comment",
            Some("close the comment with `*/`"),
        ),
        LexErrorKind::IntOutOfRange => (
            Code::BadLiteral,
            "integer literal does not fit in 64 bits",
            None,
        ),
        LexErrorKind::BadDuration => (
            Code::BadLiteral,
            "invalid duration literal",
            Some("durations are whole microseconds up to about 292,000 years: `10ms`, `1.5s`, `5min`, `1h`"),
        ),
        LexErrorKind::BadTimeOfDay => (
            Code::BadLiteral,
            "invalid time of day",
            Some("write a time of day as HH:MM or HH:MM:SS, from 00:00 to 23:59:59"),
        ),
    };
    let d = Diagnostic::error(code, e.span, msg);
    match help {
        Some(h) => d.with_help(h),
        None => d,
    }
}

/// Turns one lalrpop error into a diagnostic.
fn syntax_error(e: ParseError<usize, Token, LexError>, source: &str) -> Diagnostic {
    let len = source.len();
    match e {
        ParseError::InvalidToken { location } => Diagnostic::error(
            Code::UnexpectedChar,
            Span::new(location, location + 1),
            "invalid token",
        ),
        ParseError::UnrecognizedEof { location, expected } => {
            let at = location.min(len);
            Diagnostic::error(
                Code::UnexpectedEof,
                Span::new(at, at),
                "unexpected end of file",
            )
            .with_help(expected_help(&expected))
        }
        ParseError::UnrecognizedToken {
            token: (l, tok, r),
            expected,
        } => match mistake(source, l, r, &tok, &expected) {
            Some(d) => d,
            None => Diagnostic::error(
                Code::UnexpectedToken,
                Span::new(l, r),
                format!("unexpected {tok}"),
            )
            .with_help(expected_help(&expected)),
        },
        ParseError::ExtraToken { token: (l, tok, r) } => Diagnostic::error(
            Code::UnexpectedToken,
            Span::new(l, r),
            format!("unexpected {tok}"),
        ),
        ParseError::User { error } => lex_error(&error),
    }
}

/// A syntax error that is a known slip (from another language, or a
/// keyword used as a name), said as what to write instead.
fn mistake(
    source: &str,
    l: usize,
    r: usize,
    tok: &Token,
    expected: &[String],
) -> Option<Diagnostic> {
    let wants = |t: &str| expected.iter().any(|e| e.trim_matches('"') == t);
    let before = source.get(..l).unwrap_or("");
    let at = |l: usize, r: usize, msg: String, help: String| {
        Some(Diagnostic::error(Code::UnexpectedToken, Span::new(l, r), msg).with_help(help))
    };
    // `1sec`, `2hr`, `1m`: a number, then letters the lexer did not take
    // as a unit.
    if let Token::Ident(_) = tok {
        let start = before
            .char_indices()
            .rev()
            .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '.' || c == '_'))
            .map_or(0, |(i, c)| i + c.len_utf8());
        let word = &source[start..r];
        if word.starts_with(|c: char| c.is_ascii_digit()) {
            let unit =
                word.trim_start_matches(|c: char| c.is_ascii_digit() || c == '.' || c == '_');
            return at(
                start,
                r,
                format!("unknown duration unit `{unit}` in `{word}`"),
                "the units are us, ms, s, min and h: `500ms`, `1s`, `2h`, `1h30min`".to_owned(),
            );
        }
    }
    // `9:00`: a time of day has two-digit hours.
    if let Token::Int(h) = tok {
        let rest = &source[r..];
        if (0..10).contains(h)
            && rest.starts_with(':')
            && rest[1..].starts_with(|c: char| c.is_ascii_digit())
        {
            let minutes: String = rest[1..].chars().take_while(char::is_ascii_digit).collect();
            return at(
                l,
                r + 1 + minutes.len(),
                "a time of day needs two-digit hours".to_owned(),
                format!("write `0{h}:{minutes}`"),
            );
        }
    }
    // `fn fan(on: bool)`: a keyword where a name goes.
    let text = token_text_of(tok);
    if wants("ident") && !text.is_empty() && text.chars().all(|c| c.is_ascii_alphabetic()) {
        return at(
            l,
            r,
            format!("`{text}` is a keyword and cannot be a name"),
            format!("use another name, such as `{text}_`"),
        );
    }
    // `if x = 2`: `=` where a comparison goes.
    if matches!(tok, Token::Assign) && wants("==") {
        return at(
            l,
            r,
            "unexpected `=`".to_owned(),
            "to compare, write `==` (`=` assigns, and only as a statement)".to_owned(),
        );
    }
    // `n++`.
    if matches!(tok, Token::Plus) && before.ends_with('+') {
        let name: String = before[..before.len() - 1]
            .chars()
            .rev()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        let name = if name.is_empty() {
            "n".to_owned()
        } else {
            name
        };
        return at(
            l - 1,
            r,
            "RPL has no `++`".to_owned(),
            format!("write `{name} += 1;`"),
        );
    }
    // `elif c { … }`.
    if before.trim_end().ends_with("elif") {
        let e = before.trim_end().len();
        return at(
            e - 4,
            e,
            "RPL has no `elif`".to_owned(),
            "write `else if`".to_owned(),
        );
    }
    // A statement that ends at the end of a line without `;`.
    if wants(";") {
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        if before[line_start..].trim().is_empty() {
            let prev = before[..line_start].trim_end();
            // The end of the previous line's code (a `//` comment aside).
            let prev_line = prev.rfind('\n').map_or(0, |i| i + 1);
            let code = match prev[prev_line..].find("//") {
                Some(c) => prev[..prev_line + c].trim_end(),
                None => prev,
            };
            if !code.is_empty() && !code.ends_with([';', '{', '}']) {
                let end = code.len();
                return Some(
                    Diagnostic::error(Code::UnexpectedToken, Span::new(end, end), "missing `;`")
                        .with_label(
                            Span::new(l, r),
                            format!("the next statement starts here with {tok}"),
                        )
                        .with_help("end the statement with `;`"),
                );
            }
        }
    }
    None
}

/// The fixed text of a keyword or punctuation token (empty for a name, a
/// literal or a comment).
fn token_text_of(tok: &Token) -> &'static str {
    match tok {
        Token::Ident(_)
        | Token::Int(_)
        | Token::Float(_)
        | Token::Duration(_)
        | Token::TimeOfDay(_)
        | Token::Str(_)
        | Token::BlockComment => "",
        other => crate::lexer::token_text(other),
    }
}

/// "expected one of `;`, `}`": lalrpop names terminals as quoted strings.
fn expected_help(expected: &[String]) -> String {
    let mut names: Vec<String> = expected
        .iter()
        .map(|t| {
            let bare = t.trim_matches('"');
            match bare {
                "ident" => "a name".to_owned(),
                "int" | "float" => "a number".to_owned(),
                "duration" => "a duration".to_owned(),
                "time" => "a time of day".to_owned(),
                "string" => "a string".to_owned(),
                other => format!("`{other}`"),
            }
        })
        .collect();
    names.dedup();
    match names.len() {
        0 => "nothing can follow here".to_owned(),
        1 => format!("expected {}", names[0]),
        n if n <= 8 => format!("expected one of {}", names.join(", ")),
        _ => format!("expected one of {}, …", names[..8].join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ast::*;

    fn ok(src: &str) -> Program {
        let (p, d) = parse(src);
        assert!(d.is_empty(), "unexpected diagnostics: {d:?}");
        p
    }

    #[test]
    fn parses_every_kind_of_item() {
        let p = ok(r#"
            sensor battery: float, obstacle: bool;
            extern fn say(text: string);
            extern async fn walk_to(x: float, y: float) -> bool;
            resource legs, arms, voice;
            var trash_seen: int = 0;
            fn dist(a: float, b: float) -> float { return abs(a - b); }
            @BatteryLow [battery: float] (level: float) { when battery < 0.2 { fire(battery); } }
            @EveryHour every 1h;
            @Every9AM at 09:00;
            @TrashFinished;
            $CheckTrash uses legs { loop { wait 500ms; } } on suspend { say("stop"); } on quit { }
            #(<(BatteryLow, HelpVoice)) @EveryHour { join $CheckTrash; }
        "#);
        assert_eq!(p.items.len(), 12);
        assert!(
            matches!(&p.items[6], Item::Event(e) if e.inputs.len() == 1 && e.outputs.len() == 1)
        );
        assert!(matches!(
            &p.items[7],
            Item::Event(EventDecl {
                source: EventSource::Every(3_600_000_000, None, _),
                ..
            })
        ));
        assert!(
            matches!(&p.items[10], Item::Behaviour(b) if b.hooks.len() == 2 && b.uses.len() == 1)
        );
    }

    #[test]
    fn precedence_is_the_usual_one() {
        let p = ok("var x: bool = 1 + 2 * 3 == 7 && !false || 1 < 2;");
        let Item::Global(g) = &p.items[0] else {
            panic!()
        };
        let ExprKind::Binary(BinaryOp::Or, lhs, _) = &g.init.kind else {
            panic!("{:?}", g.init.kind)
        };
        let ExprKind::Binary(BinaryOp::And, eq, _) = &lhs.kind else {
            panic!()
        };
        let ExprKind::Binary(BinaryOp::Eq, sum, _) = &eq.kind else {
            panic!()
        };
        let ExprKind::Binary(BinaryOp::Add, _, prod) = &sum.kind else {
            panic!()
        };
        assert!(matches!(prod.kind, ExprKind::Binary(BinaryOp::Mul, _, _)));
    }

    #[test]
    fn comparisons_do_not_chain() {
        let (_, d) = parse("var x: bool = 1 < 2 < 3;");
        assert_eq!(d[0].code, Code::UnexpectedToken);
    }

    #[test]
    fn relations_with_and_without_commas() {
        let p =
            ok("#(<(HelpVoice) >(Every9AM, EveryHour)) @BatteryLow { }\n#(>>(@A), <(B)) @C { }");
        let Item::Rule(r) = &p.items[0] else { panic!() };
        assert_eq!(r.relations.len(), 2);
        assert_eq!(r.relations[1].events.len(), 2);
        let Item::Rule(r) = &p.items[1] else { panic!() };
        assert_eq!(r.relations[0].kind, RelationKind::Preempts);
    }

    #[test]
    fn nested_handlers_and_guards() {
        let p = ok("#@Call(who) when who != \"\" { join $Help(who); @Done { quit $Help; } }");
        let Item::Rule(r) = &p.items[0] else { panic!() };
        assert!(r.handler.guard.is_some());
        assert_eq!(r.handler.bindings.len(), 1);
        assert!(matches!(r.handler.body.stmts[1].kind, StmtKind::Handler(_)));
    }

    #[test]
    fn else_if_chains() {
        let p = ok("fn f(x: int) -> int { if x < 0 { return 0; } else if x < 10 { return 1; } else { return 2; } }");
        let Item::Fn(f) = &p.items[0] else { panic!() };
        let StmtKind::If { arms, els: Some(_) } = &f.body.stmts[0].kind else {
            panic!()
        };
        assert_eq!(arms.len(), 2);
    }

    #[test]
    fn recovers_and_reports_several_errors() {
        let (p, d) = parse("fn f() { let = 1; }\nfn g() { x + ; }\nvar ok: int = 1;");
        assert!(d.len() >= 2, "{d:?}");
        assert!(p.items.iter().any(|i| matches!(i, Item::Global(_))));
    }

    #[test]
    fn eof_error_points_at_the_end() {
        let src = "fn f() {";
        let (_, d) = parse(src);
        assert_eq!(d[0].code, Code::UnexpectedEof);
        assert_eq!(d[0].span.start as usize, src.len());
    }

    #[test]
    fn long_flat_expressions_are_bounded() {
        let src = format!("var x: int = 1{};", " + 1".repeat(100_000));
        let (_, d) = parse(&src);
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].code, Code::NestingTooDeep);
        let src = format!("var x: int = {}1;", "-".repeat(100_000));
        assert_eq!(parse(&src).1[0].code, Code::NestingTooDeep);
    }

    #[test]
    fn deep_nesting_hides_nothing_else() {
        // Past the limit, one group is not read; the rest of the file is.
        let deep = format!("{}1{}", "(".repeat(300), ")".repeat(300));
        let src = format!(
            "var x: int = {deep};\nvar y: int = 1 +;\nfn f() {{ let a = {}; }}\nvar z: = 2;",
            "[".repeat(300) + &"]".repeat(300)
        );
        let (p, d) = parse(&src);
        let codes: Vec<Code> = d.iter().map(|d| d.code).collect();
        assert_eq!(
            codes,
            [
                Code::NestingTooDeep,
                Code::UnexpectedToken,
                Code::NestingTooDeep,
                Code::UnexpectedToken
            ],
            "{d:?}"
        );
        assert_eq!(
            d[0].span.start,
            13 + 256,
            "at the first bracket past the limit"
        );
        assert_eq!(p.unread.len(), 2);
        let read = p
            .items
            .iter()
            .filter(|i| !matches!(i, crate::ast::Item::Error(_)))
            .count();
        assert_eq!(read, 2, "x and f are read (y and z have syntax errors)");
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_crash() {
        let src = format!("var x: int = {}1{};", "(".repeat(5000), ")".repeat(5000));
        let (_, d) = parse(&src);
        assert_eq!(d[0].code, Code::NestingTooDeep);
    }
}
