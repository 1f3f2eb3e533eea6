//! `format("lap {} at {:.2}", n, t)`: lowered by the parser into string
//! concatenation, `"lap " + string(n) + " at " + fixed(t, 2)`, so that it
//! is checked like any expression, has a static bound in bounded code and
//! needs no variadic call at run time. The format string must be a literal;
//! its placeholders are checked against the values here (E0303).
//!
//! Placeholders: `{}` (any value, as `string(x)` writes it) and `{:.N}`
//! (a float with N decimals, 0 to 17). `{{` and `}}` are braces.

use crate::ast::{BinaryOp, Expr, ExprKind, Ident};
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;

/// The name the parser lowers.
pub const NAME: &str = "format";

/// What lowering needs of the parser: its node builders (which bound a
/// tree's depth) and its diagnostics. The parser implements it, so this
/// file does not depend on the parser.
pub(crate) trait Build {
    fn call(&mut self, callee: Ident, args: Vec<Expr>, l: usize, r: usize) -> Expr;
    fn binary(&mut self, op: BinaryOp, a: Expr, b: Expr, l: usize, r: usize) -> Expr;
    fn diagnose(&mut self, d: Diagnostic);
}
/// The most decimals `{:.N}` takes (what distinguishes every f64).
pub const MAX_DECIMALS: u32 = 17;

enum Piece {
    Text(String),
    Value(Option<u32>),
}

fn pieces(text: &str) -> Result<Vec<Piece>, String> {
    let mut out = Vec::new();
    let mut run = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '{' if chars.peek() == Some(&'{') => {
                chars.next();
                run.push('{');
            }
            '}' if chars.peek() == Some(&'}') => {
                chars.next();
                run.push('}');
            }
            '{' => {
                let mut spec = String::new();
                loop {
                    match chars.next() {
                        Some('}') => break,
                        Some(c) => spec.push(c),
                        None => return Err("a `{` without its `}` (write `{{` for a brace)".into()),
                    }
                }
                let decimals = match spec.as_str() {
                    "" => None,
                    s => match s.strip_prefix(":.").and_then(|n| n.parse::<u32>().ok()) {
                        Some(n) if n <= MAX_DECIMALS => Some(n),
                        _ => {
                            return Err(format!(
                                "`{{{s}}}` is not a placeholder: write `{{}}` or `{{:.N}}` with N from 0 to {MAX_DECIMALS}"
                            ))
                        }
                    },
                };
                if !run.is_empty() {
                    out.push(Piece::Text(std::mem::take(&mut run)));
                }
                out.push(Piece::Value(decimals));
            }
            '}' => return Err("a `}` without its `{` (write `}}` for a brace)".into()),
            c => run.push(c),
        }
    }
    if !run.is_empty() {
        out.push(Piece::Text(run));
    }
    Ok(out)
}

/// The expression `format(args)` stands for, or an error expression with
/// its diagnostic in `st`.
pub(crate) fn lower(
    st: &mut impl Build,
    callee: Ident,
    args: Vec<Expr>,
    l: usize,
    r: usize,
) -> Expr {
    let span = Span::new(l, r);
    fn fail(st: &mut impl Build, span: Span, at: Span, msg: String, help: &str) -> Expr {
        st.diagnose(Diagnostic::error(Code::FormatString, at, msg).with_help(help));
        Expr::new(ExprKind::Error, span)
    }
    let mut args = args.into_iter();
    let Some(first) = args.next() else {
        return fail(
            st,
            span,
            span,
            "`format` needs a format string".into(),
            "format(\"x = {}\", x)",
        );
    };
    let ExprKind::Str(text) = &first.kind else {
        return fail(
            st,
            span,
            first.span,
            "the format string must be a string literal".into(),
            "write the text in the call: format(\"x = {}\", x)",
        );
    };
    let pieces = match pieces(text) {
        Ok(p) => p,
        Err(m) => return fail(st, span, first.span, m, "placeholders are `{}` and `{:.2}`"),
    };
    let values: Vec<Expr> = args.collect();
    let wanted = pieces
        .iter()
        .filter(|p| matches!(p, Piece::Value(_)))
        .count();
    if wanted != values.len() {
        return fail(
            st,
            span,
            span,
            format!(
                "the format string has {wanted} placeholder{}, the call gives {} value{}",
                if wanted == 1 { "" } else { "s" },
                values.len(),
                if values.len() == 1 { "" } else { "s" }
            ),
            "one `{}` or `{:.N}` per value",
        );
    }
    let name = |n: &str| Ident {
        name: n.to_owned(),
        span: callee.span,
    };
    let mut values = values.into_iter();
    let mut acc: Option<Expr> = None;
    for p in pieces {
        let part = match p {
            Piece::Text(t) => Expr::new(ExprKind::Str(t), first.span),
            Piece::Value(None) => {
                let v = values
                    .next()
                    .unwrap_or_else(|| Expr::new(ExprKind::Error, span));
                let (vl, vr) = (v.span.start as usize, v.span.end as usize);
                st.call(name("string"), vec![v], vl, vr)
            }
            Piece::Value(Some(n)) => {
                let v = values
                    .next()
                    .unwrap_or_else(|| Expr::new(ExprKind::Error, span));
                let (vl, vr) = (v.span.start as usize, v.span.end as usize);
                st.call(
                    name("fixed"),
                    vec![v, Expr::new(ExprKind::Int(i64::from(n)), first.span)],
                    vl,
                    vr,
                )
            }
        };
        acc = Some(match acc {
            None => part,
            Some(a) => st.binary(BinaryOp::Add, a, part, l, r),
        });
    }
    acc.unwrap_or_else(|| Expr::new(ExprKind::Str(String::new()), span))
}
