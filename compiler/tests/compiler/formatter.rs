//! `rpl fmt`'s two promises, on every program of the repository and on
//! generated relayouts of them: formatting changes no token (only white
//! space), and formatting twice changes nothing.

use proptest::prelude::*;
use rpl_compiler::formatter::format;
use rpl_compiler::lexer::tokenize;
use std::path::{Path, PathBuf};

fn tokens(s: &str) -> Vec<String> {
    let (t, e) = tokenize(s);
    assert!(e.is_empty(), "{e:?}");
    t.into_iter().map(|(l, _, r)| s[l..r].to_owned()).collect()
}

fn programs() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    crate::rpl_files::under(&root, &["examples", "spec", "tests/programs"])
        .into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).expect("read");
            (p, t)
        })
        .filter(|(_, t)| format(t).is_ok())
        .collect()
}

#[test]
fn every_program_keeps_its_tokens_and_is_a_fixed_point() {
    let all = programs();
    assert!(all.len() >= 50, "{} programs", all.len());
    for (p, text) in &all {
        let once = format(text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(tokens(&once), tokens(text), "{}", p.display());
        assert_eq!(
            format(&once).as_deref(),
            Ok(once.as_str()),
            "{}",
            p.display()
        );
        // The line structure stays: annotations (`//~`) keep their lines.
        let lines = |s: &str| s.lines().filter(|l| l.contains("//~")).count();
        assert_eq!(lines(&once), lines(text), "{}", p.display());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// A program's tokens, laid out again with random white space (spaces,
    /// tabs, line breaks) between them, format to the same tokens, and
    /// the result is a fixed point.
    #[test]
    fn relayouts_keep_their_tokens(pick in 0usize..1000, gaps in proptest::collection::vec(0u8..6, 4000)) {
        let all = programs();
        let (_, text) = &all[pick % all.len()];
        let (toks, _) = tokenize(text);
        let mut s = String::new();
        let mut prev = 0usize;
        for (i, (l, _, r)) in toks.iter().enumerate() {
            let orig = &text[prev..*l];
            if i > 0 {
                // Where tokens touched they still touch (`@` `Name`,
                // `f` `(`); elsewhere, white space of another shape.
                if orig.is_empty() {
                } else {
                    s.push_str(match gaps[i % gaps.len()] {
                        0 => " ",
                        1 => "   ",
                        2 => "\n",
                        3 => "\t",
                        4 => "\n\n\n  ",
                        _ => " \n ",
                    });
                }
            }
            s.push_str(&text[*l..*r]);
            prev = *r;
        }
        let once = format(&s).expect("parses");
        prop_assert_eq!(tokens(&once), tokens(&s));
        prop_assert_eq!(format(&once).expect("parses"), once);
    }
}

/// Generated programs: declarations, behaviours, rules with nested
/// handlers, functions, statements nested in blocks and expressions with
/// unary and binary operators, written as tokens.
mod generated {
    use proptest::prelude::*;

    fn expr() -> impl Strategy<Value = Vec<String>> {
        let leaf = prop_oneof![
            Just(vec!["a".to_owned()]),
            Just(vec!["level".to_owned()]),
            (0u32..100).prop_map(|n| vec![n.to_string()]),
            Just(vec!["1.5".to_owned()]),
            Just(vec!["true".to_owned()]),
            Just(vec!["\"it's {}\"".to_owned()]),
        ];
        leaf.prop_recursive(4, 24, 3, |inner| {
            prop_oneof![
                (
                    inner.clone(),
                    prop::sample::select(vec![
                        "+", "-", "*", "/", "%", "<", ">=", "==", "&&", "||"
                    ]),
                    inner.clone()
                )
                    .prop_map(|(l, op, r)| {
                        let e = [l, vec![op.to_owned()], r].concat();
                        // Comparisons do not chain: `(a < b) < c`.
                        if matches!(op, "<" | ">=" | "==") {
                            [vec!["(".to_owned()], e, vec![")".to_owned()]].concat()
                        } else {
                            e
                        }
                    }),
                (prop::sample::select(vec!["-", "!"]), inner.clone()).prop_map(|(op, e)| [
                    vec![op.to_owned()],
                    e
                ]
                .concat()),
                inner
                    .clone()
                    .prop_map(|e| [vec!["(".to_owned()], e, vec![")".to_owned()]].concat()),
                proptest::collection::vec(inner, 0..3).prop_map(|args| {
                    let mut t = vec!["f".to_owned(), "(".to_owned()];
                    for (i, a) in args.into_iter().enumerate() {
                        if i > 0 {
                            t.push(",".to_owned());
                        }
                        t.extend(a);
                    }
                    t.push(")".to_owned());
                    t
                }),
            ]
        })
    }

    fn words(s: &str) -> Vec<String> {
        s.split(' ').map(str::to_owned).collect()
    }

    fn block(stmts: Vec<Vec<String>>) -> Vec<String> {
        let mut t = vec!["{".to_owned()];
        t.extend(stmts.into_iter().flatten());
        t.push("}".to_owned());
        t
    }

    fn stmts() -> impl Strategy<Value = Vec<Vec<String>>> {
        let simple = prop_oneof![
            expr().prop_map(|e| [words("let x ="), e, words(";")].concat()),
            expr().prop_map(|e| [words("a ="), e, words(";")].concat()),
            expr().prop_map(|e| [words("log ( string ("), e, words(") ) ;")].concat()),
            Just(words("wait 1s ;")),
            Just(words("emit Done ;")),
        ];
        let stmt = simple.prop_recursive(3, 16, 3, |inner| {
            let body = proptest::collection::vec(inner, 0..3);
            prop_oneof![
                (expr(), body.clone(), body.clone()).prop_map(|(c, t, e)| {
                    [words("if"), c, block(t), words("else"), block(e)].concat()
                }),
                (expr(), body.clone()).prop_map(|(c, b)| [words("while"), c, block(b)].concat()),
                body.clone()
                    .prop_map(|b| [words("loop"), block(b)].concat()),
                body.prop_map(|b| [words("for i in 0 .. 3"), block(b)].concat()),
            ]
        });
        proptest::collection::vec(stmt, 0..4)
    }

    /// A whole program, as tokens.
    pub fn program() -> impl Strategy<Value = Vec<String>> {
        (stmts(), stmts(), stmts(), expr(), any::<bool>()).prop_map(|(b, r, n, e, nested)| {
            let mut t = words("sensor level : float ; var a : int = 0 ; @Go ; @Done ;");
            t.extend(words("extern fn log ( s : string ) ; fn f ( ) -> int"));
            t.extend(block(vec![[words("return"), e, words(";")].concat()]));
            t.extend(words("$B"));
            t.extend(block(b));
            t.extend(words("# @Go"));
            let mut rule = r;
            rule.push(words("join $B ;"));
            if nested {
                rule.push([words("@Done"), block(n)].concat());
            }
            t.extend(block(rule));
            t
        })
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Generated programs, their tokens joined by random white space and
    /// comments (touching only where the two still lex as themselves),
    /// format to the same tokens, and formatting again changes nothing.
    #[test]
    fn generated_programs_keep_their_tokens(
        toks in generated::program(),
        gaps in proptest::collection::vec(0u8..8, 64),
    ) {
        let mut s = String::new();
        for (i, t) in toks.iter().enumerate() {
            if i > 0 {
                let touch = {
                    let both = format!("{}{t}", toks[i - 1]);
                    tokenize(&both).0.len() == 2 && tokenize(&both).1.is_empty()
                };
                s.push_str(match gaps[i % gaps.len()] {
                    0 if touch => "",
                    0 | 1 => " ",
                    2 => "\n",
                    3 => "   ",
                    4 => " /* c */ ",
                    5 => " // c\n",
                    6 => "\n\n\n\t",
                    _ => " \n ",
                });
            }
            s.push_str(t);
        }
        s.push('\n');
        let once = format(&s).map_err(|e| TestCaseError::fail(format!("{e}: {s}")))?;
        prop_assert_eq!(tokens(&once), tokens(&s), "{}", s);
        prop_assert_eq!(format(&once).expect("parses"), once);
    }
}
