//! The rule priority graph.
//!
//! Each top-level rule is a node. `<(E)` on rule R puts every rule on event
//! E above R; `>(E)` and `>>(E)` put R above them (`>>` also preempts them).
//! A relation naming the rule's own event is a warning and that self edge is
//! dropped (sibling rules on the same event keep their edges). A cycle is an
//! error that shows the cycle. Levels are longest-path layers: a rule with
//! nothing below it is at level 0, any other at one more than the highest
//! rule below it. So the case study gives HelpVoice 2 > BatteryLow 1 >
//! {Every9AM, EveryHour} 0.

use super::symbols::Symbols;
use super::RuleInfo;
use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};

/// Builds the graph, reports cycles and fills in `level` and `preempts`.
pub fn assign_levels(
    program: &Program,
    syms: &Symbols,
    rules: &mut [RuleInfo],
    diags: &mut Vec<Diagnostic>,
) {
    let decls: Vec<&RuleDecl> = program
        .items
        .iter()
        .filter_map(|i| match i {
            Item::Rule(r) => Some(r),
            _ => None,
        })
        .collect();
    let mut on_event: Vec<Vec<u32>> = vec![Vec::new(); syms.events.len()];
    for (i, r) in rules.iter().enumerate() {
        if let Some(v) = on_event.get_mut(r.event as usize) {
            v.push(i as u32);
        }
    }
    // The graph, with two helper nodes per event so that its size is
    // linear in the program: `R >(E)` is R -> down(E) -> every rule on E,
    // and `R <(E)` is every rule on E -> up(E) -> R. (Edges to each rule
    // would be quadratic: 10,000 rules `>(S)` over 10,000 rules on S make
    // 10^8 edges.) Nodes `0..n` are rules; helper nodes carry no level.
    let n = rules.len();
    let ne = syms.events.len();
    let down = |e: u32| n + 2 * e as usize;
    let up = |e: u32| n + 2 * e as usize + 1;
    let mut below: Vec<Vec<u32>> = vec![Vec::new(); n + 2 * ne];
    let mut used = vec![false; 2 * ne];
    for decl in &decls {
        let Some(ri) = decl.id.get().map(RuleId::ix) else {
            continue;
        };
        let own = rules[ri].event;
        for rel in &decl.relations {
            for name in &rel.events {
                let Some(ev) = syms.expect_event(name, diags) else {
                    continue;
                };
                let on = &on_event[ev as usize];
                if ev == own {
                    diags.push(
                        Diagnostic::error(
                            Code::SelfRelation,
                            name.span,
                            format!("this rule handles `@{}` itself; the relation to itself is ignored", name.name),
                        )
                        .with_help("a rule is neither above nor below itself; remove the name, unless you mean other rules on the same event"),
                    );
                } else if on.is_empty() {
                    diags.push(Diagnostic::error(
                        Code::RelationWithoutRules,
                        name.span,
                        format!(
                            "no rule handles `@{}`, so this relation orders nothing",
                            name.name
                        ),
                    ));
                }
                if rel.kind == RelationKind::Preempts {
                    rules[ri]
                        .preempts
                        .extend(on.iter().copied().filter(|&o| o != ri as u32));
                }
                if ev == own {
                    // Its siblings only, one by one (the shared helper node
                    // would put the rule below itself).
                    for &o in on.iter().filter(|&&o| o != ri as u32) {
                        match rel.kind {
                            RelationKind::Lower => below[o as usize].push(ri as u32),
                            RelationKind::Higher | RelationKind::Preempts => below[ri].push(o),
                        }
                    }
                    continue;
                }
                match rel.kind {
                    RelationKind::Lower => {
                        below[up(ev)].push(ri as u32);
                        used[2 * ev as usize + 1] = true;
                    }
                    RelationKind::Higher | RelationKind::Preempts => {
                        below[ri].push(down(ev) as u32);
                        used[2 * ev as usize] = true;
                    }
                }
            }
        }
    }
    for (e, on) in on_event.iter().enumerate() {
        let e = e as u32;
        if used[2 * e as usize] {
            below[down(e)].extend(on.iter().copied());
        }
        if used[2 * e as usize + 1] {
            for &o in on {
                below[o as usize].push(up(e) as u32);
            }
        }
    }
    for list in below
        .iter_mut()
        .chain(rules.iter_mut().map(|r| &mut r.preempts))
    {
        list.sort_unstable();
        list.dedup();
    }

    let sccs = strongly_connected(&below);
    let mut cyclic = false;
    for scc in sccs.iter().filter(|c| c.len() > 1) {
        cyclic = true;
        // The cycle as rules: helper nodes are left out of the message.
        let cycle: Vec<u32> = find_cycle(&below, scc)
            .into_iter()
            .filter(|&v| (v as usize) < n)
            .collect();
        let text: Vec<String> = cycle
            .iter()
            .map(|&r| format!("@{}", event_name(syms, rules[r as usize].event)))
            .collect();
        let first = decls[cycle[0] as usize];
        let mut d = Diagnostic::error(
            Code::PriorityCycle,
            first.handler.event.span,
            "rule priorities form a cycle",
        )
        .with_note(format!("cycle (each above the next): {}", text.join(" > ")))
        .with_help("remove one of the relations so that the rules can be ordered");
        for &r in &cycle[1..cycle.len().saturating_sub(1)] {
            d = d.with_label(decls[r as usize].handler.event.span, "part of the cycle");
        }
        diags.push(d);
    }
    if cyclic {
        return;
    }
    // Longest path to a sink, in reverse topological order (Tarjan emits
    // SCCs sinks first): a rule is one above the highest rule below it;
    // a helper node passes the highest rule below it on.
    let mut reach = vec![0u32; below.len()];
    let mut level = vec![0u32; n];
    for scc in &sccs {
        let v = scc[0] as usize;
        let l = below[v]
            .iter()
            .map(|&b| reach[b as usize])
            .max()
            .unwrap_or(0);
        if v < n {
            level[v] = l;
            reach[v] = l + 1;
        } else {
            reach[v] = l;
        }
    }
    for (r, l) in rules.iter_mut().zip(level) {
        r.level = l;
    }
}

fn event_name(syms: &Symbols, ev: u32) -> &str {
    syms.events
        .get(ev as usize)
        .map_or("?", |e| e.name.as_str())
}

/// Tarjan's algorithm, iterative (no recursion depth to exhaust). SCCs come
/// out in reverse topological order: every SCC after the ones it reaches.
fn strongly_connected(edges: &[Vec<u32>]) -> Vec<Vec<u32>> {
    let n = edges.len();
    let mut index = vec![u32::MAX; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut next = 0u32;
    for root in 0..n {
        if index[root] != u32::MAX {
            continue;
        }
        let mut work: Vec<(usize, usize)> = vec![(root, 0)];
        while let Some(&mut (v, ref mut i)) = work.last_mut() {
            if *i == 0 && index[v] == u32::MAX {
                index[v] = next;
                low[v] = next;
                next += 1;
                stack.push(v);
                on_stack[v] = true;
            }
            if let Some(&w) = edges[v].get(*i) {
                *i += 1;
                let w = w as usize;
                if index[w] == u32::MAX {
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            work.pop();
            if let Some(&(parent, _)) = work.last() {
                low[parent] = low[parent].min(low[v]);
            }
            if low[v] == index[v] {
                let mut scc = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    scc.push(w as u32);
                    if w == v {
                        break;
                    }
                }
                scc.sort_unstable();
                out.push(scc);
            }
        }
    }
    out
}

/// A cycle inside one SCC, from its smallest rule back to it.
fn find_cycle(edges: &[Vec<u32>], scc: &[u32]) -> Vec<u32> {
    let start = scc[0];
    let mut inside = vec![false; edges.len()];
    for &v in scc {
        inside[v as usize] = true;
    }
    // Breadth-first search inside the SCC for the shortest way back.
    let mut prev = vec![u32::MAX; edges.len()];
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(v) = queue.pop_front() {
        for &w in &edges[v as usize] {
            if !inside[w as usize] {
                continue;
            }
            if w == start {
                // Walk back from v to start, then read it forwards.
                let mut path = vec![v];
                while *path.last().unwrap_or(&start) != start {
                    let back = prev[*path.last().unwrap_or(&start) as usize];
                    path.push(back);
                }
                path.reverse();
                path.push(start);
                return path;
            }
            if prev[w as usize] == u32::MAX {
                prev[w as usize] = v;
                queue.push_back(w);
            }
        }
    }
    vec![start, start]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tarjan_orders_sinks_first() {
        // 0 -> 1 -> 2, 3 -> 1
        let e = vec![vec![1], vec![2], vec![], vec![1]];
        let s = strongly_connected(&e);
        let pos = |x: u32| s.iter().position(|c| c.contains(&x)).unwrap();
        assert!(pos(2) < pos(1) && pos(1) < pos(0) && pos(1) < pos(3));
    }

    #[test]
    fn finds_a_cycle() {
        // 0 -> 1 -> 2 -> 0
        let e = vec![vec![1], vec![2], vec![0]];
        let s = strongly_connected(&e);
        assert_eq!(s.len(), 1);
        assert_eq!(find_cycle(&e, &s[0]), vec![0, 1, 2, 0]);
    }

    #[test]
    fn two_cycle() {
        let e = vec![vec![1], vec![0]];
        let s = strongly_connected(&e);
        assert_eq!(find_cycle(&e, &s[0]), vec![0, 1, 0]);
    }
}
