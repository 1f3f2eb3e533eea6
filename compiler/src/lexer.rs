//! The lexer: source text to `(start, Token, end)` triples for the parser.
//!
//! Lexical errors do not stop lexing: the bad text is reported as a
//! [`LexError`] and skipped, so the parser still sees the rest of the file
//! and can report its own errors too.

use crate::span::Span;
use logos::{FilterResult, Logos};
use std::fmt;

/// Microseconds per unit of a duration literal.
const US_PER_S: i64 = 1_000_000;
const US_PER_MIN: i64 = 60 * US_PER_S;
const US_PER_H: i64 = 60 * US_PER_MIN;

/// What went wrong at one place in the text.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum LexErrorKind {
    /// A character that starts no token.
    #[default]
    UnexpectedChar,
    /// A string literal with no closing quote on its line.
    UnterminatedString,
    /// A `\x` escape RPL does not know.
    BadEscape,
    /// A `/*` comment with no `*/`.
    UnterminatedComment,
    /// An integer literal outside i64.
    IntOutOfRange,
    /// A duration that is out of range or not a whole number of microseconds.
    BadDuration,
    /// A time of day such as `25:00`.
    BadTimeOfDay,
}

/// A lexical error and where it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LexError {
    pub kind: LexErrorKind,
    pub span: Span,
}

/// A token. Sigils (`@ $ #`) are tokens of their own, so white space may
/// follow them, as the paper's listings do (`join $ CheckTrash;`).
#[derive(Logos, Clone, Debug, PartialEq)]
#[logos(error = LexErrorKind)]
#[logos(skip r"[ \t\r\n\f]+")]
#[logos(skip(r"//[^\n]*", allow_greedy = true))]
pub enum Token {
    #[token("/*", block_comment)]
    BlockComment,

    // Sigils.
    #[token("@")]
    At,
    #[token("$")]
    Dollar,
    #[token("#")]
    Hash,

    // Punctuation.
    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token(",")]
    Comma,
    #[token(";")]
    Semi,
    #[token(":")]
    Colon,
    #[token("->")]
    Arrow,
    #[token("..")]
    DotDot,
    #[token(".")]
    Dot,
    #[token("::")]
    ColonColon,
    #[token("=>")]
    FatArrow,
    #[token("|")]
    Pipe,
    /// A `{` that opens fields (`Pose { x: 1.0 }`, `type P = { x: float }`):
    /// the lexer looks past it for `name :`, which no block can start with,
    /// so the grammar tells a record from a block without backtracking.
    LBraceField,

    // Operators. `>>` is only meaningful in rule relations.
    #[token("=")]
    Assign,
    #[token("+=")]
    PlusAssign,
    #[token("-=")]
    MinusAssign,
    #[token("*=")]
    StarAssign,
    #[token("/=")]
    SlashAssign,
    #[token("==")]
    EqEq,
    #[token("!=")]
    NotEq,
    #[token("<")]
    Lt,
    #[token("<=")]
    Le,
    #[token(">")]
    Gt,
    #[token(">=")]
    Ge,
    #[token(">>")]
    GtGt,
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    #[token("%")]
    Percent,
    #[token("!")]
    Bang,
    #[token("&&")]
    AndAnd,
    #[token("||")]
    OrOr,

    // Keywords.
    #[token("sensor")]
    Sensor,
    #[token("extern")]
    Extern,
    #[token("async")]
    Async,
    #[token("fn")]
    Fn,
    #[token("resource")]
    Resource,
    #[token("var")]
    Var,
    #[token("const")]
    Const,
    #[token("let")]
    Let,
    #[token("if")]
    If,
    #[token("else")]
    Else,
    #[token("while")]
    While,
    #[token("loop")]
    Loop,
    #[token("for")]
    For,
    #[token("in")]
    In,
    #[token("break")]
    Break,
    #[token("continue")]
    Continue,
    #[token("return")]
    Return,
    #[token("wait")]
    Wait,
    #[token("until")]
    Until,
    #[token("or")]
    Or,
    #[token("emit")]
    Emit,
    #[token("fire")]
    Fire,
    #[token("when")]
    When,
    #[token("every")]
    Every,
    #[token("at")]
    AtKw,
    #[token("uses")]
    Uses,
    #[token("on")]
    On,
    #[token("join")]
    Join,
    #[token("suspend")]
    Suspend,
    #[token("resume")]
    Resume,
    #[token("quit")]
    Quit,
    #[token("restart")]
    Restart,
    #[token("from")]
    From,
    #[token("true")]
    True,
    #[token("false")]
    False,
    #[token("type")]
    Type,
    #[token("enum")]
    Enum,
    #[token("match")]
    Match,
    #[token("import")]
    Import,
    #[token("within")]
    Within,

    // Literals and names.
    #[regex(r"[A-Za-z_][A-Za-z0-9_]*", |lex| lex.slice().to_owned())]
    Ident(String),
    #[regex(r"[0-9][0-9_]*", int_literal)]
    Int(i64),
    #[regex(r"[0-9][0-9_]*\.[0-9][0-9_]*([eE][+-]?[0-9]+)?", float_literal)]
    #[regex(r"[0-9][0-9_]*[eE][+-]?[0-9]+", float_literal)]
    Float(f64),
    /// A duration literal, in microseconds.
    #[regex(r"[0-9][0-9_]*(\.[0-9][0-9_]*)?(us|ms|s|min|h)([0-9][0-9_]*(\.[0-9][0-9_]*)?(us|ms|s|min|h))*", duration_literal)]
    Duration(i64),
    /// A time of day (`09:00`, `17:30:15`), in microseconds since midnight.
    #[regex(r"[0-9][0-9]:[0-9][0-9](:[0-9][0-9])?", time_literal)]
    TimeOfDay(i64),
    #[regex(r#""([^"\\\n]|\\[^\n])*""#, string_literal)]
    #[regex(r#""([^"\\\n]|\\[^\n])*"#, unterminated_string)]
    Str(String),
}

fn block_comment(lex: &mut logos::Lexer<Token>) -> FilterResult<(), LexErrorKind> {
    match lex.remainder().find("*/") {
        Some(end) => {
            lex.bump(end + 2);
            FilterResult::Skip
        }
        None => {
            lex.bump(lex.remainder().len());
            FilterResult::Error(LexErrorKind::UnterminatedComment)
        }
    }
}

fn digits(text: &str) -> String {
    text.chars().filter(|&c| c != '_').collect()
}

fn int_literal(lex: &mut logos::Lexer<Token>) -> Result<i64, LexErrorKind> {
    digits(lex.slice())
        .parse()
        .map_err(|_| LexErrorKind::IntOutOfRange)
}

fn float_literal(lex: &mut logos::Lexer<Token>) -> f64 {
    // The regex admits only text that Rust's float parser accepts
    // (correctly rounded, the same on every platform).
    digits(lex.slice()).parse().unwrap_or(f64::NAN)
}

/// Parses `1.5s` and `1h30min` exactly, with the one duration parser
/// (`rpl_bytecode::duration`): `0.1s` is exactly 100 000 µs.
fn duration_literal(lex: &mut logos::Lexer<Token>) -> Result<i64, LexErrorKind> {
    rpl_bytecode::duration::parse(lex.slice()).ok_or(LexErrorKind::BadDuration)
}

fn time_literal(lex: &mut logos::Lexer<Token>) -> Result<i64, LexErrorKind> {
    let mut parts = lex.slice().split(':').map(|p| p.parse::<i64>());
    let h = parts.next().and_then(Result::ok).unwrap_or(99);
    let m = parts.next().and_then(Result::ok).unwrap_or(99);
    let s = parts.next().map_or(Ok(0), |r| r).unwrap_or(99);
    if h < 24 && m < 60 && s < 60 {
        Ok(h * US_PER_H + m * US_PER_MIN + s * US_PER_S)
    } else {
        Err(LexErrorKind::BadTimeOfDay)
    }
}

fn unterminated_string(_: &mut logos::Lexer<Token>) -> Result<String, LexErrorKind> {
    Err(LexErrorKind::UnterminatedString)
}

fn string_literal(lex: &mut logos::Lexer<Token>) -> Result<String, LexErrorKind> {
    let s = lex.slice();
    unescape(&s[1..s.len() - 1])
}

fn unescape(body: &str) -> Result<String, LexErrorKind> {
    let mut out = String::with_capacity(body.len());
    let mut chars = body.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some('r') => out.push('\r'),
            Some('0') => out.push('\0'),
            Some('\\') => out.push('\\'),
            Some('"') => out.push('"'),
            Some('u') => {
                let rest = chars.as_str();
                let close = rest.find('}').ok_or(LexErrorKind::BadEscape)?;
                let hex = rest
                    .strip_prefix('{')
                    .and_then(|r| r.get(..close - 1))
                    .ok_or(LexErrorKind::BadEscape)?;
                let code = u32::from_str_radix(hex, 16).map_err(|_| LexErrorKind::BadEscape)?;
                out.push(char::from_u32(code).ok_or(LexErrorKind::BadEscape)?);
                chars = rest[close + 1..].chars();
            }
            _ => return Err(LexErrorKind::BadEscape),
        }
    }
    Ok(out)
}

/// The token stream the parser consumes, with lexical errors set aside.
///
/// It also bounds bracket nesting: a bracket past `max_depth` open ones
/// is not read. Its whole group, to the matching closer, becomes an empty
/// stand-in (`(0)`, `[]`, `{}`) and its span is recorded, so that no later
/// pass recurses deeper than that and the rest of the file is still read.
pub struct Lexer<'src> {
    inner: logos::Lexer<'src, Token>,
    pub errors: Vec<LexError>,
    depth: usize,
    max_depth: usize,
    /// Each group that went past `max_depth`: from its opener to its
    /// closer (or the end of the text), in order.
    pub too_deep: Vec<Span>,
    /// The stand-in tokens still to give, last first.
    queued: Vec<(usize, Token, usize)>,
    /// Added to every offset: where this text starts in a program of
    /// several files (`crate::sources`).
    base: usize,
}

impl<'src> Lexer<'src> {
    pub fn new(source: &'src str) -> Self {
        Lexer::with_max_depth(source, usize::MAX)
    }

    pub fn with_max_depth(source: &'src str, max_depth: usize) -> Self {
        Lexer {
            inner: Token::lexer(source),
            errors: Vec::new(),
            depth: 0,
            max_depth,
            too_deep: Vec::new(),
            queued: Vec::new(),
            base: 0,
        }
    }

    /// A lexer whose offsets start at `base` (one file of several).
    pub fn at(source: &'src str, max_depth: usize, base: usize) -> Self {
        Lexer {
            base,
            ..Lexer::with_max_depth(source, max_depth)
        }
    }
}

impl Iterator for Lexer<'_> {
    type Item = Result<(usize, Token, usize), LexError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(t) = self.queued.pop() {
            return Some(Ok(t));
        }
        loop {
            let tok = self.inner.next()?;
            let range = self.inner.span();
            let range = range.start + self.base..range.end + self.base;
            match tok {
                Ok(mut tok) => {
                    if tok == Token::LBrace && opens_fields(&self.inner) {
                        tok = Token::LBraceField;
                    }
                    match tok {
                        Token::LParen | Token::LBrace | Token::LBraceField | Token::LBracket => {
                            if self.depth >= self.max_depth {
                                return Some(Ok(self.skip_group(tok, range)));
                            }
                            self.depth += 1;
                        }
                        Token::RParen | Token::RBrace | Token::RBracket => {
                            self.depth = self.depth.saturating_sub(1)
                        }
                        _ => {}
                    }
                    return Some(Ok((range.start, tok, range.end)));
                }
                Err(kind) => {
                    // A bad literal still stands for a literal, so the
                    // parser goes on without a second, confusing error.
                    let stand_in = match kind {
                        LexErrorKind::UnterminatedString | LexErrorKind::BadEscape => {
                            Some(Token::Str(String::new()))
                        }
                        LexErrorKind::IntOutOfRange => Some(Token::Int(0)),
                        LexErrorKind::BadDuration => Some(Token::Duration(0)),
                        LexErrorKind::BadTimeOfDay => Some(Token::TimeOfDay(0)),
                        LexErrorKind::UnexpectedChar | LexErrorKind::UnterminatedComment => None,
                    };
                    self.errors.push(LexError {
                        kind,
                        span: Span::new(range.start, range.end),
                    });
                    if let Some(tok) = stand_in {
                        return Some(Ok((range.start, tok, range.end)));
                    }
                }
            }
        }
    }
}

impl Lexer<'_> {
    /// Skips the group `open` starts (at `range`), to its matching closer,
    /// records it, and gives the stand-in's first token.
    fn skip_group(&mut self, open: Token, range: core::ops::Range<usize>) -> (usize, Token, usize) {
        let mut depth = 1usize;
        let mut end = range.end;
        while let Some(tok) = self.inner.next() {
            end = self.inner.span().end + self.base;
            match tok {
                Ok(Token::LParen | Token::LBrace | Token::LBracket) => depth += 1,
                Ok(Token::RParen | Token::RBrace | Token::RBracket) => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
        }
        self.too_deep.push(Span::new(range.start, end));
        let close = match open {
            Token::LParen => Token::RParen,
            Token::LBracket => Token::RBracket,
            _ => Token::RBrace,
        };
        self.queued.push((end, close, end));
        if open == Token::LParen {
            self.queued.push((range.end, Token::Int(0), range.end));
        }
        (range.start, open, range.end)
    }
}

/// Whether the tokens after a `{` are `name :` (and not `name ::`).
fn opens_fields(after: &logos::Lexer<Token>) -> bool {
    let mut peek = after.clone();
    matches!(peek.next(), Some(Ok(Token::Ident(_))))
        && matches!(peek.next(), Some(Ok(Token::Colon)))
}

/// Every keyword, in the order the lexer declares them: the one list that
/// completion, the editor grammar (`editors/vscode`) and the spec's test
/// of the grammar read (each is checked to lex as one keyword token).
pub const KEYWORDS: &[&str] = &[
    "sensor", "extern", "async", "fn", "resource", "var", "const", "let", "if", "else", "while",
    "loop", "for", "in", "break", "continue", "return", "wait", "until", "or", "emit", "fire",
    "when", "every", "at", "uses", "on", "join", "suspend", "resume", "quit", "restart", "from",
    "true", "false", "type", "enum", "match", "import", "within",
];

/// All tokens of `source` and the lexical errors, for tests and tools.
pub fn tokenize(source: &str) -> (Vec<(usize, Token, usize)>, Vec<LexError>) {
    let mut lexer = Lexer::new(source);
    let tokens = lexer.by_ref().filter_map(Result::ok).collect();
    (tokens, lexer.errors)
}

impl fmt::Display for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Token::Ident(s) => write!(f, "identifier `{s}`"),
            Token::Int(n) => write!(f, "integer `{n}`"),
            Token::Float(x) => write!(f, "number `{x}`"),
            Token::Duration(_) => f.write_str("duration literal"),
            Token::TimeOfDay(_) => f.write_str("time of day"),
            Token::Str(_) => f.write_str("string literal"),
            other => write!(f, "`{}`", token_text(other)),
        }
    }
}

/// The fixed text of a punctuation or keyword token.
pub fn token_text(tok: &Token) -> &'static str {
    use Token::*;
    match tok {
        BlockComment => "/*",
        At => "@",
        Dollar => "$",
        Hash => "#",
        LParen => "(",
        RParen => ")",
        LBrace => "{",
        RBrace => "}",
        LBracket => "[",
        RBracket => "]",
        Comma => ",",
        Semi => ";",
        Colon => ":",
        Arrow => "->",
        DotDot => "..",
        Dot => ".",
        ColonColon => "::",
        FatArrow => "=>",
        Pipe => "|",
        LBraceField => "{",
        Assign => "=",
        PlusAssign => "+=",
        MinusAssign => "-=",
        StarAssign => "*=",
        SlashAssign => "/=",
        EqEq => "==",
        NotEq => "!=",
        Lt => "<",
        Le => "<=",
        Gt => ">",
        Ge => ">=",
        GtGt => ">>",
        Plus => "+",
        Minus => "-",
        Star => "*",
        Slash => "/",
        Percent => "%",
        Bang => "!",
        AndAnd => "&&",
        OrOr => "||",
        Sensor => "sensor",
        Extern => "extern",
        Async => "async",
        Fn => "fn",
        Resource => "resource",
        Var => "var",
        Const => "const",
        Let => "let",
        If => "if",
        Else => "else",
        While => "while",
        Loop => "loop",
        For => "for",
        In => "in",
        Break => "break",
        Continue => "continue",
        Return => "return",
        Wait => "wait",
        Until => "until",
        Or => "or",
        Emit => "emit",
        Fire => "fire",
        When => "when",
        Every => "every",
        AtKw => "at",
        Uses => "uses",
        On => "on",
        Join => "join",
        Suspend => "suspend",
        Resume => "resume",
        Quit => "quit",
        Restart => "restart",
        From => "from",
        True => "true",
        False => "false",
        Type => "type",
        Enum => "enum",
        Match => "match",
        Import => "import",
        Within => "within",
        Ident(_) | Int(_) | Float(_) | Duration(_) | TimeOfDay(_) | Str(_) => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(src: &str) -> Vec<Token> {
        let (t, e) = tokenize(src);
        assert!(e.is_empty(), "unexpected lex errors {e:?}");
        t.into_iter().map(|(_, t, _)| t).collect()
    }

    fn errs(src: &str) -> Vec<LexErrorKind> {
        tokenize(src).1.into_iter().map(|e| e.kind).collect()
    }

    #[test]
    fn sigils_may_be_followed_by_space() {
        assert_eq!(
            toks("join $ CheckTrash;"),
            vec![
                Token::Join,
                Token::Dollar,
                Token::Ident("CheckTrash".into()),
                Token::Semi
            ]
        );
        assert_eq!(toks("@ X")[0], Token::At);
        assert_eq!(toks("#(")[0], Token::Hash);
    }

    #[test]
    fn relation_operators() {
        assert_eq!(
            toks("< > >> >="),
            vec![Token::Lt, Token::Gt, Token::GtGt, Token::Ge]
        );
    }

    #[test]
    fn durations_are_exact_microseconds() {
        assert_eq!(
            toks("10ms 2s 1.5s 5min 1h 0.1s"),
            vec![
                Token::Duration(10_000),
                Token::Duration(2_000_000),
                Token::Duration(1_500_000),
                Token::Duration(300_000_000),
                Token::Duration(3_600_000_000),
                Token::Duration(100_000),
            ]
        );
        assert_eq!(errs("0.0001ms"), vec![LexErrorKind::BadDuration]);
        assert_eq!(errs("9999999999999999h"), vec![LexErrorKind::BadDuration]);
    }

    #[test]
    fn compound_durations_are_one_literal() {
        assert_eq!(
            toks("1h30min 1s500ms 250us 1h0.5min"),
            vec![
                Token::Duration(5_400_000_000),
                Token::Duration(1_500_000),
                Token::Duration(250),
                Token::Duration(3_630_000_000),
            ]
        );
        // Units largest first, each once: what `string(d)` prints.
        assert_eq!(errs("30min1h"), vec![LexErrorKind::BadDuration]);
        assert_eq!(errs("1s1s"), vec![LexErrorKind::BadDuration]);
    }

    #[test]
    fn times_of_day() {
        assert_eq!(toks("09:00"), vec![Token::TimeOfDay(9 * US_PER_H)]);
        assert_eq!(
            toks("23:59:30"),
            vec![Token::TimeOfDay(
                23 * US_PER_H + 59 * US_PER_MIN + 30 * US_PER_S
            )]
        );
        assert_eq!(errs("24:00"), vec![LexErrorKind::BadTimeOfDay]);
        assert_eq!(errs("12:60"), vec![LexErrorKind::BadTimeOfDay]);
    }

    #[test]
    fn numbers_and_ranges() {
        assert_eq!(
            toks("0..10 1.25 3e2 1_000"),
            vec![
                Token::Int(0),
                Token::DotDot,
                Token::Int(10),
                Token::Float(1.25),
                Token::Float(300.0),
                Token::Int(1000)
            ]
        );
        assert_eq!(
            errs("99999999999999999999"),
            vec![LexErrorKind::IntOutOfRange]
        );
    }

    #[test]
    fn strings_and_escapes() {
        assert_eq!(
            toks(r#""a\n\"b\" \u{41}""#),
            vec![Token::Str("a\n\"b\" A".into())]
        );
        assert_eq!(errs(r#""abc"#), vec![LexErrorKind::UnterminatedString]);
        assert_eq!(errs(r#""\q""#), vec![LexErrorKind::BadEscape]);
        assert_eq!(errs(r#""\u{zz}""#), vec![LexErrorKind::BadEscape]);
        assert_eq!(errs(r#""\u{d800}""#), vec![LexErrorKind::BadEscape]);
    }

    #[test]
    fn comments_are_skipped() {
        assert_eq!(toks("a // b\n/* c\n d */ e").len(), 2);
        assert_eq!(
            errs("/* never closed"),
            vec![LexErrorKind::UnterminatedComment]
        );
    }

    #[test]
    fn every_keyword_is_one_keyword_token() {
        for k in KEYWORDS {
            let (toks, errs) = tokenize(k);
            assert!(errs.is_empty() && toks.len() == 1, "{k}");
            assert_eq!(token_text(&toks[0].1), *k, "{k} is a keyword token");
        }
        // An identifier that is not in the list is a name.
        assert!(matches!(tokenize("sensors").0[0].1, Token::Ident(_)));
    }

    #[test]
    fn keywords_are_not_identifiers() {
        assert_eq!(
            toks("every at wait until"),
            vec![Token::Every, Token::AtKw, Token::Wait, Token::Until]
        );
        assert_eq!(toks("everyone"), vec![Token::Ident("everyone".into())]);
    }

    #[test]
    fn bad_characters_are_reported_and_skipped() {
        let (t, e) = tokenize("a ` b");
        assert_eq!(t.len(), 2);
        assert_eq!(e[0].span, Span::new(2, 3));
    }

    #[test]
    fn spans_cover_the_token_text() {
        let (t, _) = tokenize("let  speed");
        assert_eq!((t[1].0, t[1].2), (5, 10));
    }
}
