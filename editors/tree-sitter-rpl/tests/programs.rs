//! The tree-sitter grammar against the compiler, on every program of the
//! repository that the compiler parses: the tree has no error, as many
//! declarations as the compiler's tree and as many statements in each
//! block, and highlighting (tree-sitter-highlight, as editors run it)
//! gives every keyword, `@event`, `$behaviour`, `#`, duration and time of
//! day the compiler's lexer finds its capture.

use rpl_compiler::ast::{Block, Item, Program, StmtKind};
use rpl_compiler::lexer::{token_text, tokenize, Token, KEYWORDS};
use std::path::{Path, PathBuf};
use tree_sitter::{Node, Parser};
use tree_sitter_highlight::{HighlightConfiguration, HighlightEvent, Highlighter};

#[path = "../../../tests/support/rpl_files.rs"]
mod rpl_files;

fn programs() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dirs = ["examples", "spec", "tests/programs", "fuzz/regressions"];
    rpl_files::under(&root, &dirs)
        .into_iter()
        .filter_map(|p| {
            let t = std::fs::read_to_string(&p).ok()?;
            let (_, diags) = rpl_compiler::parser::parse(&t);
            let clean = tokenize(&t).1.is_empty() && !diags.iter().any(|d| d.is_error());
            clean.then_some((p, t))
        })
        .collect()
}

fn parser() -> Parser {
    let mut p = Parser::new();
    p.set_language(&tree_sitter_rpl::LANGUAGE.into())
        .expect("language");
    p
}

/// The first error or missing node, with its line.
fn first_error(n: Node) -> Option<String> {
    if n.is_error() || n.is_missing() {
        return Some(format!(
            "{} at line {}",
            n.kind(),
            n.start_position().row + 1
        ));
    }
    let mut c = n.walk();
    let children: Vec<Node> = n.children(&mut c).collect();
    children.into_iter().find_map(first_error)
}

/// Statement counts of every block, in source order, from the
/// compiler's tree.
fn compiler_blocks(p: &Program) -> Vec<(usize, usize)> {
    fn block(b: &Block, out: &mut Vec<(usize, usize)>) {
        out.push((b.span.start as usize, b.stmts.len()));
        for s in &b.stmts {
            match &s.kind {
                StmtKind::If { arms, els } => {
                    for (_, b) in arms {
                        block(b, out);
                    }
                    if let Some(b) = els {
                        block(b, out);
                    }
                }
                StmtKind::While { body, .. }
                | StmtKind::Loop(body)
                | StmtKind::For { body, .. }
                | StmtKind::ForEach { body, .. }
                | StmtKind::When { body, .. } => block(body, out),
                StmtKind::Match { arms, .. } => {
                    for a in arms {
                        block(&a.body, out);
                    }
                }
                StmtKind::Handler(h) => block(&h.body, out),
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    for i in &p.items {
        match i {
            Item::Fn(f) => block(&f.body, &mut out),
            Item::Behaviour(b) => {
                block(&b.body, &mut out);
                for h in &b.hooks {
                    block(&h.body, &mut out);
                }
            }
            Item::Rule(r) => block(&r.handler.body, &mut out),
            Item::Event(e) => {
                if let rpl_compiler::ast::EventSource::Detector(b) = &e.source {
                    block(b, &mut out);
                }
            }
            _ => {}
        }
    }
    out.sort();
    out
}

fn tree_blocks(n: Node, out: &mut Vec<(usize, usize)>) {
    if n.kind() == "block" {
        out.push((n.start_byte(), n.named_child_count()));
    }
    let mut c = n.walk();
    for ch in n.children(&mut c) {
        tree_blocks(ch, out);
    }
}

#[test]
fn every_program_parses_as_the_compiler_parses_it() {
    let all = programs();
    assert!(all.len() >= 60, "{} programs", all.len());
    let mut parser = parser();
    for (path, text) in &all {
        let tree = parser.parse(text, None).expect("a tree");
        let root = tree.root_node();
        if let Some(e) = first_error(root) {
            panic!("{}: {e}", path.display());
        }
        let (program, _) = rpl_compiler::parser::parse(text);
        assert_eq!(
            root.named_children(&mut root.walk())
                .filter(|n| !n.kind().ends_with("comment"))
                .count(),
            program.items.len(),
            "{}: declarations",
            path.display()
        );
        let mut ours = Vec::new();
        tree_blocks(root, &mut ours);
        // A block's named children are its statements and comments.
        let mut ours: Vec<(usize, usize)> = ours
            .into_iter()
            .map(|(at, _)| {
                let n = root
                    .descendant_for_byte_range(at, at + 1)
                    .and_then(|n| n.parent())
                    .expect("block");
                let stmts = n
                    .named_children(&mut n.walk())
                    .filter(|c| !c.kind().ends_with("comment"))
                    .count();
                (at, stmts)
            })
            .collect();
        ours.sort();
        // Blocks the parser made up for a lowering (`wait until c or d`)
        // have no `{` of their own.
        let theirs: Vec<(usize, usize)> = compiler_blocks(&program)
            .into_iter()
            .filter(|(at, _)| text.as_bytes().get(*at) == Some(&b'{'))
            .collect();
        assert_eq!(ours, theirs, "{}: blocks", path.display());
    }
}

#[test]
fn text_that_does_not_parse_gives_an_error_node() {
    let mut parser = parser();
    for bad in [
        "$A { let = 1; }",
        "#@Go { join A; }",
        "sensor x float;",
        "@E every;",
    ] {
        let tree = parser.parse(bad, None).expect("a tree");
        assert!(first_error(tree.root_node()).is_some(), "{bad}");
    }
}

/// The capture the highlighting must give a lexer token, if any.
fn wanted(tok: &Token, prev: Option<&Token>) -> Option<&'static str> {
    let text = token_text(tok);
    Some(match tok {
        Token::Duration(_) => "constant.numeric.duration",
        Token::TimeOfDay(_) => "constant.numeric.time",
        Token::Ident(_) if matches!(prev, Some(Token::At)) => "label",
        Token::Ident(_) if matches!(prev, Some(Token::Dollar)) => "type",
        Token::At => "label",
        Token::Dollar => "type",
        Token::Hash => "attribute",
        _ if text == "true" || text == "false" => "constant.builtin.boolean",
        _ if KEYWORDS.contains(&text) => match text {
            "if" | "else" | "while" | "loop" | "for" | "in" | "break" | "continue" | "return"
            | "match" | "when" | "or" | "wait" | "until" | "every" | "at" | "within" | "from" => {
                "keyword.control"
            }
            "join" | "suspend" | "resume" | "quit" | "restart" | "emit" | "fire" | "uses"
            | "on" => "keyword.operator",
            _ => "keyword.storage",
        },
        _ => return None,
    })
}

#[test]
fn highlighting_gives_keywords_sigils_durations_and_times_their_captures() {
    let names: Vec<String> = tree_sitter_rpl::HIGHLIGHTS_QUERY
        .lines()
        .flat_map(|l| l.split_whitespace())
        .filter_map(|w| w.strip_prefix('@'))
        .map(|w| w.trim_end_matches([')', ']']).to_owned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut config = HighlightConfiguration::new(
        tree_sitter_rpl::LANGUAGE.into(),
        "rpl",
        tree_sitter_rpl::HIGHLIGHTS_QUERY,
        "",
        "",
    )
    .expect("the query compiles");
    config.configure(&names);
    let mut highlighter = Highlighter::new();
    let mut checked = 0usize;
    for (path, text) in programs() {
        // Per byte: the innermost capture over it.
        let mut at: Vec<Option<usize>> = vec![None; text.len()];
        let mut stack: Vec<usize> = Vec::new();
        for ev in highlighter
            .highlight(&config, text.as_bytes(), None, None, |_| None)
            .expect("highlights")
        {
            match ev.expect("event") {
                HighlightEvent::HighlightStart(h) => stack.push(h.0),
                HighlightEvent::HighlightEnd => {
                    stack.pop();
                }
                HighlightEvent::Source { start, end } => {
                    for b in &mut at[start..end] {
                        *b = stack.last().copied();
                    }
                }
            }
        }
        let (tokens, _) = tokenize(&text);
        let mut prev: Option<&Token> = None;
        for (l, t, r) in &tokens {
            if let Some(want) = wanted(t, prev) {
                let got: Vec<Option<&str>> =
                    (*l..*r).map(|i| at[i].map(|h| names[h].as_str())).collect();
                assert!(
                    got.iter().all(|g| *g == Some(want)),
                    "{}: `{}` at byte {l}: want {want}, got {:?}",
                    path.display(),
                    &text[*l..*r],
                    got[0]
                );
                checked += 1;
            }
            prev = Some(t);
        }
    }
    assert!(checked > 2000, "{checked} tokens checked");
}
