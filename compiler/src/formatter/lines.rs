//! The line layout: indentation and the spacing between tokens on a
//! line, after the tree's pass (`shape.rs`) has decided where lines break.
//! It keeps the line breaks it is given, so comments, blank lines and the
//! corpora's `//~` annotations stay on their lines:
//!
//! - each line is indented four spaces per `{`, `(` and `[` open before
//!   it (a line that starts by closing them is indented as the line that
//!   opened them);
//! - a run of spaces between two tokens on a line becomes one space;
//!   none is kept after `(` and `[` or before `)`, `]`, `,`, `;` and `:`,
//!   nor around `.` and `..`; one follows `,`, `:` and `;`; `=`, `+=`
//!   (each assignment), `->`, `=>`, `{` and `}` have one on each side
//!   (`{}` stays empty);
//! - the gap before a comment that ends a line of code is kept (aligned
//!   comments stay aligned);
//! - trailing white space goes, blank lines are at most one in a row,
//!   none at the start or the end, and the file ends with one newline;
//!   tabs in indentation become spaces.
//!
//! Lines inside a block comment are left as they are.

use crate::lexer::{tokenize, Token};

/// `source` laid out in lines; `None` when it has lexical errors.
pub(super) fn layout(source: &str) -> Option<String> {
    let (tokens, errors) = tokenize(source);
    if !errors.is_empty() {
        return None;
    }
    // Per byte: inside a token (strings and block comments included).
    let mut depth_at: Vec<(usize, i32)> = Vec::with_capacity(tokens.len());
    let mut depth = 0i32;
    for (l, t, _) in &tokens {
        match t {
            Token::LBrace | Token::LBraceField | Token::LParen | Token::LBracket => depth += 1,
            Token::RBrace | Token::RParen | Token::RBracket => depth -= 1,
            _ => {}
        }
        depth_at.push((*l, depth));
    }
    let blocks = block_comments(source, &tokens);
    let mut out = String::with_capacity(source.len());
    let mut blank_run = 0usize;
    let mut line_start = 0usize;
    let mut ti = 0usize; // first token at or after the line
    let mut depth_before = 0i32;
    for raw in source.split_inclusive('\n') {
        let line_end = line_start + raw.len();
        let text = raw.trim_end_matches(['\n', '\r']);
        // Tokens that start on this line.
        let first = ti;
        while ti < tokens.len() && tokens[ti].0 < line_end {
            ti += 1;
        }
        let line_tokens = &tokens[first..ti];
        // A line that begins inside a block comment stays as it is.
        let inside = blocks
            .iter()
            .any(|b| b.start < line_start && line_start < b.end);
        if inside {
            out.push_str(text);
            out.push('\n');
            blank_run = 0;
            if let Some(&(_, d)) = depth_at.get(ti.wrapping_sub(1)) {
                if ti > first {
                    depth_before = d;
                }
            }
            line_start = line_end;
            continue;
        }
        if text.trim().is_empty() {
            blank_run += 1;
            line_start = line_end;
            continue;
        }
        if blank_run > 0 && !out.is_empty() {
            out.push('\n');
        }
        blank_run = 0;
        // Indentation: the depth before the line, less the closers it
        // starts with.
        let leading_closers = line_tokens
            .iter()
            .take_while(|t| matches!(t.1, Token::RBrace | Token::RParen | Token::RBracket))
            .count() as i32;
        let level = (depth_before - leading_closers).max(0) as usize;
        for _ in 0..level {
            out.push_str("    ");
        }
        out.push_str(&layout_line(source, line_start, text.len(), line_tokens));
        out.push('\n');
        if let Some(&(_, d)) = depth_at.get(ti.wrapping_sub(1)) {
            if ti > first {
                depth_before = d;
            }
        }
        line_start = line_end;
    }
    while out.ends_with("\n\n") {
        out.pop();
    }
    if out.is_empty() {
        return Some(String::new());
    }
    Some(out)
}

/// The block comments of `source`: they lie in the gaps between tokens
/// (the lexer skips them), where `//` starts a line comment instead.
fn block_comments(source: &str, tokens: &[(usize, Token, usize)]) -> Vec<std::ops::Range<usize>> {
    let mut gaps = Vec::with_capacity(tokens.len() + 1);
    let mut at = 0;
    for (l, _, r) in tokens {
        gaps.push(at..*l);
        at = *r;
    }
    gaps.push(at..source.len());
    let mut out = Vec::new();
    for g in gaps {
        let mut i = g.start;
        while i < g.end {
            let rest = &source[i..g.end];
            if rest.starts_with("//") {
                i += rest.find('\n').unwrap_or(rest.len());
            } else if let Some(body) = rest.strip_prefix("/*") {
                let end = body.find("*/").map_or(g.end, |e| i + 2 + e + 2);
                out.push(i..end);
                i = end;
            } else {
                i += rest.chars().next().map_or(1, char::len_utf8);
            }
        }
    }
    out
}

/// One line's code, from its first token, with the spacing rules; the gap
/// before a trailing comment as it was.
fn layout_line(source: &str, start: usize, len: usize, toks: &[(usize, Token, usize)]) -> String {
    let end = start + len;
    let text = &source[start..end];
    if toks.is_empty() {
        // Only a comment (or white space) on the line.
        return text.trim().to_owned();
    }
    let mut out = String::new();
    let mut prev: Option<&(usize, Token, usize)> = None;
    for t in toks {
        if let Some(p) = prev {
            let gap = &source[p.2..t.0.min(end)];
            out.push_str(&spacing(&p.1, &t.1, gap));
        }
        // A token that runs past the line (a block comment) is cut at it.
        out.push_str(&source[t.0..t.2.min(end)]);
        prev = Some(t);
    }
    // What follows the last token: a line comment, with its gap.
    if let Some(p) = prev {
        if p.2 < end {
            let rest = &source[p.2..end];
            let trimmed = rest.trim_start();
            if !trimmed.is_empty() {
                let gap = &rest[..rest.len() - trimmed.len()];
                out.push_str(if gap.is_empty() { " " } else { gap });
                out.push_str(trimmed.trim_end());
            }
        }
    }
    out
}

/// The white space between tokens `a` and `b`, given the author's `gap`.
fn spacing(a: &Token, b: &Token, gap: &str) -> String {
    use Token::*;
    // A comment between them (a block comment is a token here, a line
    // comment cannot be mid-line): keep the gap's own shape.
    if gap.contains("/*") || gap.contains("//") {
        return gap.to_owned();
    }
    match (a, b) {
        (LParen | LBracket, _) => String::new(),
        (LBrace | LBraceField, RBrace) if gap.is_empty() => String::new(),
        (_, RParen | RBracket | Comma | Semi | Colon) => String::new(),
        (Dot | DotDot, _) | (_, Dot | DotDot) => String::new(),
        (Comma | Colon | Semi | Arrow | FatArrow | LBrace | LBraceField, _)
        | (_, Arrow | FatArrow | LBrace | LBraceField | RBrace) => " ".to_owned(),
        (Assign | PlusAssign | MinusAssign | StarAssign | SlashAssign, _)
        | (_, Assign | PlusAssign | MinusAssign | StarAssign | SlashAssign) => " ".to_owned(),
        _ if gap.is_empty() => String::new(),
        _ => " ".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::layout as format;

    #[test]
    fn indents_by_nesting_and_tidies_spacing() {
        let src = "$A {\nlet x = f( 1 ,2 )  ;\n      if x > 0 {\n  wait 1s;\n}\n}\n";
        assert_eq!(
            format(src).unwrap(),
            "$A {\n    let x = f(1, 2);\n    if x > 0 {\n        wait 1s;\n    }\n}\n"
        );
    }

    #[test]
    fn keeps_comments_line_breaks_and_one_blank_line() {
        let src = "sensor a: float;    // aligned\nsensor bb: bool;    // aligned\n\n\n\n/* a\n   block */\n$A {} //~ W0605\n";
        assert_eq!(
            format(src).unwrap(),
            "sensor a: float;    // aligned\nsensor bb: bool;    // aligned\n\n/* a\n   block */\n$A {} //~ W0605\n"
        );
    }

    #[test]
    fn is_idempotent_and_refuses_what_does_not_lex() {
        let src = "#(<(A) >(B)) @E {\n  join $X(1,2);\n    @F { quit $X; }\n}\n";
        let once = format(src).unwrap();
        assert_eq!(format(&once).unwrap(), once);
        assert_eq!(format("$A { \"unterminated }\n"), None);
    }
}
