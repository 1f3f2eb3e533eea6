//! Keeps `spec/` true: its examples parse and produce what it says.

use rpl_compiler::{check, parser, Code};

const GRAMMAR: &str = include_str!("../../../spec/grammar.md");
const DIAGNOSTICS: &str = include_str!("../../../spec/diagnostics.md");

/// Fenced blocks whose info string starts with `lang`: (info, body, line).
fn blocks<'a>(doc: &'a str, lang: &str) -> Vec<(&'a str, String, usize)> {
    let mut out = Vec::new();
    let mut lines = doc.lines().enumerate();
    while let Some((i, line)) = lines.next() {
        let Some(info) = line.strip_prefix("```") else {
            continue;
        };
        let mut body = String::new();
        for (_, l) in lines.by_ref() {
            if l.starts_with("```") {
                break;
            }
            body.push_str(l);
            body.push('\n');
        }
        if info.split(',').next() == Some(lang) {
            out.push((info, body, i + 1));
        }
    }
    out
}

#[test]
fn spec_grammar_examples_parse() {
    let examples = blocks(GRAMMAR, "rpl");
    assert!(examples.len() >= 7, "grammar.md lost its examples");
    for (_, body, line) in examples {
        let (_, diags) = parser::parse(&body);
        assert!(
            diags.is_empty(),
            "grammar.md example at line {line} does not parse: {diags:?}\n{body}"
        );
    }
}

#[test]
fn spec_grammar_names_every_keyword_and_operator() {
    let ebnf: String = blocks(GRAMMAR, "ebnf").into_iter().map(|b| b.1).collect();
    let keywords = "sensor extern async fn resource var let if else while loop for in break continue \
                    return wait until emit fire when every at uses on join suspend resume quit true false \
                    type enum match within import";
    let ops = "@ $ # ( ) { } [ ] , ; : -> .. . :: => | = += -= *= /= == != < <= > >= >> + - * / % ! && ||";
    for word in keywords.split_whitespace().chain(ops.split_whitespace()) {
        // Each must be a terminal of the lexer...
        let (toks, errs) = rpl_compiler::lexer::tokenize(word);
        assert!(
            errs.is_empty() && toks.len() == 1,
            "`{word}` is not one token"
        );
        // ...and appear quoted in the EBNF.
        assert!(
            ebnf.contains(&format!("\"{word}\"")),
            "grammar.md EBNF never mentions \"{word}\""
        );
    }
}

#[test]
fn spec_diagnostics_document_every_code_with_an_example_that_produces_it() {
    for code in Code::ALL {
        assert!(
            DIAGNOSTICS.contains(&format!("## {}", code.as_str())),
            "diagnostics.md has no section for {code}"
        );
    }
    let mut exemplified = std::collections::BTreeSet::new();
    for (info, body, line) in blocks(DIAGNOSTICS, "rpl") {
        let want = info.split(',').nth(1).map(str::trim).expect("rpl,CODE");
        let code =
            Code::parse(want).unwrap_or_else(|| panic!("line {line}: `{want}` is not a code"));
        let c = check(&body);
        assert!(
            c.diagnostics.iter().any(|d| d.code == code),
            "diagnostics.md example at line {line} should give {want} but gives {:?}\n{body}",
            c.diagnostics
                .iter()
                .map(|d| d.code.as_str())
                .collect::<Vec<_>>()
        );
        exemplified.insert(code);
    }
    for code in Code::ALL {
        // No program produces an internal error: that is the point of it.
        if !matches!(code, Code::SourceTooLarge | Code::TooLarge | Code::Internal) {
            assert!(
                exemplified.contains(code),
                "diagnostics.md has no example for {code}"
            );
        }
    }
}
