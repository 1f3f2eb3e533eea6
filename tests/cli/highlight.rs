//! The editor grammar (`editors/vscode/syntaxes/rpl.tmLanguage.json`)
//! against the compiler's lexer: every example and test program is
//! tokenized by both (the grammar by vscode-textmate, as VS Code does),
//! and every keyword, `@event`, `$behaviour`, duration and time of day
//! the lexer finds must get its scope from the grammar.
//!
//! Needs node and `npm ci` in `editors/vscode`; `.ci/run` does both and
//! runs it with `--ignored`.

use rpl_compiler::lexer::{token_text, tokenize, Token, KEYWORDS};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn rpl_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rpl_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rpl") {
            out.push(p);
        }
    }
}

/// A token as the grammar gives it: line, start and end (UTF-16 columns),
/// scopes.
type TmToken = (usize, usize, usize, Vec<String>);

/// What the grammar must say about a lexer token, if anything.
fn wanted(tok: &Token, prev: Option<&Token>) -> Option<&'static str> {
    match tok {
        Token::Duration(_) => Some("constant.numeric.duration"),
        Token::TimeOfDay(_) => Some("constant.numeric.time-of-day"),
        Token::Ident(_) if matches!(prev, Some(Token::At)) => Some("entity.name.event"),
        Token::Ident(_) if matches!(prev, Some(Token::Dollar)) => Some("entity.name.behaviour"),
        Token::Hash => Some("keyword.other.rule"),
        t if KEYWORDS.contains(&token_text(t)) => {
            if matches!(token_text(t), "true" | "false") {
                Some("constant.language")
            } else if [
                "if", "else", "while", "loop", "for", "in", "break", "continue", "return", "match",
                "when", "or", "wait", "until", "every", "at", "within", "from",
            ]
            .contains(&token_text(t))
            {
                Some("keyword.control")
            } else if [
                "join", "suspend", "resume", "quit", "restart", "emit", "fire", "uses", "on",
            ]
            .contains(&token_text(t))
            {
                Some("keyword.other")
            } else {
                Some("storage.type")
            }
        }
        _ => None,
    }
}

#[test]
#[ignore = "needs node and `npm ci` in editors/vscode: .ci/run installs them and runs it"]
fn the_grammar_gives_every_token_its_scope() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rpl_files(&root.join("examples"), &mut files);
    rpl_files(&root.join("tests/programs/ok"), &mut files);
    files.sort();
    assert!(files.len() >= 20, "{} programs", files.len());
    let out = std::process::Command::new("node")
        .arg(root.join("editors/vscode/test/tokens.mjs"))
        .args(&files)
        .output()
        .expect("node runs (install it, and `npm ci` in editors/vscode)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let all: BTreeMap<String, Vec<TmToken>> = serde_json::from_slice(&out.stdout).expect("JSON");
    let mut checked: BTreeMap<&str, usize> = BTreeMap::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("read");
        let tm = &all[&f.display().to_string()];
        let starts: Vec<usize> = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        let (toks, _) = tokenize(&text);
        for (i, (l, tok, _)) in toks.iter().enumerate() {
            let prev = i.checked_sub(1).map(|j| &toks[j].1);
            let Some(want) = wanted(tok, prev) else {
                continue;
            };
            let line = starts.partition_point(|&s| s <= *l) - 1;
            // The grammar's columns are UTF-16 units.
            let col: usize = text[starts[line]..*l].chars().map(char::len_utf16).sum();
            let scopes = tm
                .iter()
                .find(|t| t.0 == line && t.1 <= col && col < t.2)
                .map(|t| t.3.clone())
                .unwrap_or_default();
            assert!(
                scopes.iter().any(|s| s.starts_with(want)),
                "{}:{}:{}: {tok} should be `{want}`, the grammar says {scopes:?}",
                f.display(),
                line + 1,
                col + 1
            );
            *checked.entry(want).or_insert(0) += 1;
        }
    }
    // Every kind of token was met, many times.
    for (kind, min) in [
        ("storage.type", 50),
        ("keyword.control", 50),
        ("keyword.other", 50),
        ("entity.name.event", 50),
        ("entity.name.behaviour", 50),
        ("constant.numeric.duration", 30),
        ("constant.numeric.time-of-day", 2),
        ("keyword.other.rule", 20),
    ] {
        assert!(
            checked.get(kind).copied().unwrap_or(0) >= min,
            "{kind}: {checked:?}"
        );
    }
}

/// The grammar's keyword patterns list exactly the lexer's keywords.
#[test]
fn the_grammar_knows_every_keyword() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let g: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("editors/vscode/syntaxes/rpl.tmLanguage.json"))
            .expect("grammar"),
    )
    .expect("JSON");
    let mut words: Vec<String> = Vec::new();
    for p in g["repository"]["keywords"]["patterns"]
        .as_array()
        .expect("patterns")
    {
        let m = p["match"].as_str().expect("match");
        let inner = m.trim_start_matches("\\b(?:").trim_end_matches(")\\b");
        words.extend(inner.split('|').map(str::to_owned));
    }
    words.sort();
    let mut lexer: Vec<String> = KEYWORDS.iter().map(|s| s.to_string()).collect();
    lexer.sort();
    assert_eq!(words, lexer);
}
