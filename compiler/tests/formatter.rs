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
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).expect("dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rpl") {
                out.push(p);
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for d in ["examples", "spec", "tests/programs"] {
        walk(&root.join(d), &mut files);
    }
    files.sort();
    files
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
        assert_eq!(format(&once).as_deref(), Ok(once.as_str()), "{}", p.display());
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
