//! `rpl fmt`: one layout for RPL source (`docs/editors.md`).
//!
//! Two passes. The syntax tree decides the structure (`shape`): every
//! declaration starts a line; a block that holds a block, or that the
//! author broke, has each statement on a line and its `}` on its own
//! (other blocks may stay on one line: `@F { suspend $A; join $B; }`);
//! `} else` shares a line,
//! binary operators have a space on each side and unary ones none, a
//! sigil touches its name. The line layout (`lines`) then indents by
//! nesting and tidies the spacing. Both change white space only, never a
//! token, and never a gap that holds a comment, so comments stay where
//! they are; the author's line breaks are kept where the tree allows
//! them. Text that does not parse is refused: a formatter must not guess.

mod lines;
mod shape;

/// Why a text was not formatted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Refused {
    /// It does not lex (an unterminated string or comment, a stray byte).
    Lex,
    /// It lexes but the parser reports an error: its code and message
    /// (a syntax error, or one the parser checks, as a format string's
    /// placeholders, E0303).
    Syntax(String),
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Refused::Lex => "it does not lex",
            Refused::Syntax(first) => return write!(f, "the parser says {first}"),
        })
    }
}

/// A file whose first line starts with this is left as written (a test of the
/// paper's spacing, `$ Name`, must keep it).
pub const SKIP: &str = "// rpl fmt: skip";

/// `source` formatted.
///
/// # Errors
/// [`Refused`] when it does not lex or parse.
pub fn format(source: &str) -> Result<String, Refused> {
    if source.lines().next().is_some_and(|l| l.starts_with(SKIP)) {
        return Ok(source.to_owned());
    }
    let (tokens, errors) = crate::lexer::tokenize(source);
    if !errors.is_empty() {
        return Err(Refused::Lex);
    }
    let (program, diags) = crate::parser::parse(source);
    if let Some(d) = diags.iter().find(|d| d.is_error()) {
        return Err(Refused::Syntax(format!("error[{}]: {}", d.code, d.message)));
    }
    let shaped = shape::Plan::new(source, tokens, &program).apply();
    lines::layout(&shaped).ok_or(Refused::Lex)
}

#[cfg(test)]
mod tests {
    use super::{format, Refused};

    #[test]
    fn the_tree_breaks_declarations_and_blocks_that_hold_blocks() {
        let src = "sensor a: float; resource legs;\n$A uses legs { let x = a;\n wait 1s; }\n#@Go { join $A; @Stop { quit $A; resume $B; } }\n";
        assert_eq!(
            format(src).unwrap(),
            "sensor a: float;\nresource legs;\n$A uses legs {\n    let x = a;\n    wait 1s;\n}\n#@Go {\n    join $A;\n    @Stop { quit $A; resume $B; }\n}\n"
        );
    }

    #[test]
    fn one_statement_stays_on_its_line_and_else_joins_its_brace() {
        let src = "fn f(x: int) -> int {\n    if x > 0 { return 1; }\n    else { return -x; }\n}\n";
        assert_eq!(
            format(src).unwrap(),
            "fn f(x: int) -> int {\n    if x > 0 { return 1; } else { return -x; }\n}\n"
        );
    }

    #[test]
    fn operators_are_spaced_by_what_the_tree_says_they_are() {
        let src = "fn f(a: int, b: int) -> int {\n    return a-b*- a+(- b)%2;\n}\nvar g : bool = ! true&&false;\n";
        assert_eq!(
            format(src).unwrap(),
            "fn f(a: int, b: int) -> int {\n    return a - b * -a + (-b) % 2;\n}\nvar g: bool = !true && false;\n"
        );
    }

    #[test]
    fn comments_hold_their_gaps_and_sigils_touch_their_names() {
        let src = "#@Go { join $ A; /* why */ quit $B; // end\n}\n";
        let out = format(src).unwrap();
        assert_eq!(out, "#@Go {\n    join $A; /* why */ quit $B; // end\n}\n");
        assert_eq!(format(&out).unwrap(), out);
    }

    #[test]
    fn a_file_marked_skip_is_left_as_written() {
        let src = "// rpl fmt: skip\n@ Go;   $ A { }\n";
        assert_eq!(format(src).unwrap(), src);
    }

    #[test]
    fn rule_headers_and_operations_touch_as_the_paper_writes_them() {
        let src = "# (< (A) > ( B)) @ Go { join$X; }\n";
        assert_eq!(format(src).unwrap(), "#(<(A) >(B)) @Go { join $X; }\n");
    }

    #[test]
    fn refuses_what_does_not_lex_or_parse() {
        assert_eq!(format("$A { \"unterminated }\n"), Err(Refused::Lex));
        assert!(
            matches!(format("$A { let = ; }\n"), Err(Refused::Syntax(m)) if m.starts_with("error[E00"))
        );
        // A format mismatch is the parser's too, and said as what it is.
        let r = format("$A { log(format(\"{} {}\", 1)); }\n");
        assert!(
            matches!(&r, Err(Refused::Syntax(m)) if m.contains("E0303") && m.contains("placeholders")),
            "{r:?}"
        );
    }
}
