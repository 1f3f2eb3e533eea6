//! W0503: a behaviour that takes arguments, joined by more than one rule.
//! A join while it runs for another rule adopts it (semantics §2.5): it
//! keeps the arguments it runs with, and the new ones are not taken. That
//! is the rule, but a program that passes different arguments from two
//! rules usually expects the second to be heard; `restart` runs it anew.

use crate::ast::{BehaviourOp, Block, Item, Part, Program, Stmt, StmtKind};
use crate::diagnostic::{Code, Diagnostic};
use crate::sema::symbols::Symbols;
use crate::span::Span;
use std::collections::BTreeMap;

/// Warns at each join, past the first rule's, of a behaviour with
/// parameters that several rules join.
pub fn check(program: &Program, syms: &Symbols, diags: &mut Vec<Diagnostic>) {
    // Behaviour → the first join site of each rule that joins it.
    let mut joins: BTreeMap<u32, Vec<(usize, Span)>> = BTreeMap::new();
    let mut rule = 0usize;
    for item in &program.items {
        let Item::Rule(r) = item else { continue };
        let mut sites = Vec::new();
        handler_joins(&r.handler.body, &mut sites);
        for (b, span) in sites {
            let list = joins.entry(b).or_default();
            if !list.iter().any(|(x, _)| *x == rule) {
                list.push((rule, span));
            }
        }
        rule += 1;
    }
    for (b, list) in joins {
        let Some(info) = syms.behaviours.get(b as usize) else {
            continue;
        };
        // An instanced behaviour's join starts an instance of its own.
        if info.params.is_empty() || list.len() < 2 || info.instances > 0 {
            continue;
        }
        let rules: Vec<String> = list.iter().map(|(r, _)| format!("#{r}")).collect();
        for (_, span) in &list[1..] {
            // The code's severity (a warning) comes from its row.
            diags.push(
                Diagnostic::error(
                    Code::AdoptedArguments,
                    *span,
                    format!(
                        "`${}` takes arguments and is joined by rules {}: a join while it runs for another rule adopts it, and these arguments are not taken",
                        info.name,
                        rules.join(", ")
                    ),
                )
                .with_help("`restart` runs it anew with them; or give each rule its own behaviour"),
            );
        }
    }
}

/// The joins with arguments in a handler's body and its nested handlers.
fn handler_joins(body: &Block, out: &mut Vec<(u32, Span)>) {
    for s in &body.stmts {
        stmt_joins(s, out);
    }
}

fn stmt_joins(s: &Stmt, out: &mut Vec<(u32, Span)>) {
    match &s.kind {
        StmtKind::Op {
            op: BehaviourOp::Join,
            args,
            id,
            ..
        } if !args.is_empty() => {
            if let Some(b) = id.get() {
                out.push((b.0, s.span));
            }
        }
        StmtKind::Handler(h) => handler_joins(&h.body, out),
        _ => s.for_each_part(&mut |p| {
            if let Part::Block(b) = p {
                handler_joins(b, out);
            }
        }),
    }
}
