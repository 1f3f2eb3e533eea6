//! Real-time checks: detectors, hooks and rule bodies run to completion
//! inside a tick, so they must be non-recursive and loop only with a static
//! trip count, through any functions they call. This finds the loops and
//! cycles that break it, with the call chain to them; the bound itself is
//! counted on the bytecode (`rpl_bytecode::bound`), in instructions, by
//! code generation and again by the verifier.

use super::symbols::Symbols;
use super::Bounds;
use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;

/// Why a body has no static bound.
#[derive(Clone, Debug)]
enum Unbounded {
    /// A loop, at `at`.
    Loop { at: Span, via: Vec<u32>, site: Span },
    /// A call cycle through these functions (first repeated last).
    Recursion {
        cycle: Vec<u32>,
        via: Vec<u32>,
        site: Span,
    },
}

impl Unbounded {
    fn called(mut self, f: u32, span: Span) -> Unbounded {
        match &mut self {
            Unbounded::Loop { via, site, .. } | Unbounded::Recursion { via, site, .. } => {
                via.insert(0, f);
                *site = span;
            }
        }
        self
    }
}

#[derive(Clone)]
enum State {
    Todo,
    Active,
    Done(Result<(), Unbounded>),
}

struct Bounder<'a> {
    syms: &'a Symbols,
    fns: Vec<Option<&'a FnDecl>>,
    memo: Vec<State>,
    stack: Vec<u32>,
}

/// Whether a piece of code has a static bound, and if not, why.
type Cost = Result<(), Unbounded>;

impl<'a> Bounder<'a> {
    fn fn_bound(&mut self, f: u32) -> Cost {
        match self.memo[f as usize].clone() {
            State::Done(r) => r,
            State::Active => {
                let pos = self.stack.iter().position(|&g| g == f).unwrap_or(0);
                let mut cycle = self.stack[pos..].to_vec();
                cycle.push(f);
                Err(Unbounded::Recursion {
                    cycle,
                    via: Vec::new(),
                    site: Span::default(),
                })
            }
            State::Todo => {
                let Some(decl) = self.fns[f as usize] else {
                    return Ok(());
                };
                self.memo[f as usize] = State::Active;
                self.stack.push(f);
                let r = self.block(&decl.body);
                self.stack.pop();
                self.memo[f as usize] = State::Done(r.clone());
                r
            }
        }
    }

    fn block(&mut self, b: &Block) -> Cost {
        b.stmts.iter().try_for_each(|s| self.stmt(s))
    }

    fn stmt(&mut self, s: &Stmt) -> Cost {
        match &s.kind {
            StmtKind::Let { init, .. } => self.expr(init),
            StmtKind::Assign { target, value, .. } => {
                self.expr(target)?;
                self.expr(value)
            }
            StmtKind::Expr(e) => self.expr(e),
            // The first reason found is the one reported: the walk keeps
            // the order the diagnostics have always had.
            StmtKind::If { arms, els } => {
                els.as_ref().map_or(Ok(()), |b| self.block(b))?;
                for (c, body) in arms {
                    self.expr(c)?;
                    self.block(body)?;
                }
                Ok(())
            }
            StmtKind::For {
                start, end, body, ..
            } if static_trips(self.syms, start, end).is_some() => {
                self.block(body)?;
                self.expr(start)?;
                self.expr(end)
            }
            StmtKind::ForEach { list, body, .. } => {
                self.block(body)?;
                self.expr(list)
            }
            StmtKind::Match { scrutinee, arms } => {
                arms.iter().try_for_each(|a| self.block(&a.body))?;
                self.expr(scrutinee)
            }
            StmtKind::While { .. } | StmtKind::Loop(_) | StmtKind::For { .. } => {
                let keyword = match s.kind {
                    StmtKind::While { .. } => 5,
                    StmtKind::Loop(_) => 4,
                    _ => 3,
                };
                let at = Span::new(s.span.start as usize, s.span.start as usize + keyword);
                Err(Unbounded::Loop {
                    at,
                    via: Vec::new(),
                    site: s.span,
                })
            }
            StmtKind::Break | StmtKind::Continue | StmtKind::Handler(_) | StmtKind::Error => Ok(()),
            StmtKind::Return(e) => e.as_ref().map_or(Ok(()), |e| self.expr(e)),
            StmtKind::Wait(e) | StmtKind::WaitUntil(e, None) => self.expr(e),
            StmtKind::WaitUntil(e, Some(each)) => {
                self.expr(e)?;
                self.stmt(each)
            }
            StmtKind::Emit { args, .. } | StmtKind::Fire(args) => self.exprs(args),
            StmtKind::Op { args, instance, .. } => {
                self.exprs(args)?;
                instance.as_ref().map_or(Ok(()), |k| self.expr(k))
            }
            StmtKind::When { cond, body } => {
                self.expr(cond)?;
                self.block(body)
            }
        }
    }

    fn exprs(&mut self, es: &[Expr]) -> Cost {
        es.iter().try_for_each(|e| self.expr(e))
    }

    fn expr(&mut self, e: &Expr) -> Cost {
        if let ExprKind::Call(_, _, target) = &e.kind {
            if let CallTarget::Fn(f) = target.get() {
                self.fn_bound(f.0).map_err(|u| u.called(f.0, e.span))?;
            }
        }
        // The first subexpression without a bound, in source order.
        let mut cost = Ok(());
        e.for_each_child(&mut |c| {
            if cost.is_ok() {
                cost = self.expr(c);
            }
        });
        cost
    }
}

/// The number of times `for i in start..end` runs, when both ends are
/// constants and it is at most 65535 (what a bounded loop may run).
pub fn static_trips(syms: &Symbols, start: &Expr, end: &Expr) -> Option<u64> {
    let a = super::symbols::const_int(start, syms, 0)?;
    let b = super::symbols::const_int(end, syms, 0)?;
    let n = b.saturating_sub(a).max(0);
    (n <= u16::MAX as i64).then_some(n as u64)
}

/// Checks every bounded body: a loop without a static trip count or a
/// call cycle is an error, with the call chain to it. Returns which script
/// functions bounded code calls.
pub fn check(program: &Program, syms: &Symbols, diags: &mut Vec<Diagnostic>) -> Bounds {
    let mut fns: Vec<Option<&FnDecl>> = vec![None; syms.fns.len()];
    for item in &program.items {
        if let Item::Fn(f) = item {
            if let Some(i) = f.id.get() {
                fns[i.ix()] = Some(f);
            }
        }
    }
    let mut b = Bounder {
        syms,
        memo: vec![State::Todo; fns.len()],
        fns,
        stack: Vec::new(),
    };
    for item in &program.items {
        match item {
            Item::Event(e) => {
                let EventSource::Detector(body) = &e.source else {
                    continue;
                };
                let what = format!("the detector of `@{}`", e.name.name);
                report(syms, b.block(body), &what, diags);
            }
            Item::Behaviour(beh) => {
                for h in &beh.hooks {
                    let what = format!("the `on {}` hook of `${}`", h.kind.name(), beh.name.name);
                    report(syms, b.block(&h.body), &what, diags);
                }
            }
            Item::Rule(r) => handler_check(&mut b, syms, &r.handler, diags),
            _ => {}
        }
    }
    Bounds {
        bounded_fns: b.memo.iter().map(|m| !matches!(m, State::Todo)).collect(),
    }
}

/// A handler (its guard and body) and the handlers inside it.
fn handler_check(b: &mut Bounder, syms: &Symbols, h: &Handler, diags: &mut Vec<Diagnostic>) {
    let guard = h.guard.as_ref().map_or(Ok(()), |g| b.expr(g));
    let cost = guard.and_then(|()| b.block(&h.body));
    let what = format!("a rule on `@{}`", h.event.name);
    report(syms, cost, &what, diags);
    for s in &h.body.stmts {
        if let StmtKind::Handler(inner) = &s.kind {
            handler_check(b, syms, inner, diags);
        }
    }
}

fn names(syms: &Symbols, fns: &[u32]) -> String {
    fns.iter()
        .map(|&f| syms.fns.get(f as usize).map_or("?", |i| i.name.as_str()))
        .collect::<Vec<_>>()
        .join(" → ")
}

/// Reports why `cost` has no bound, if it has none.
fn report(syms: &Symbols, cost: Cost, what: &str, diags: &mut Vec<Diagnostic>) {
    match cost {
        Ok(()) => {}
        Err(Unbounded::Loop { at, via, .. }) if via.is_empty() => {
            diags.push(
                Diagnostic::error(Code::LoopInBounded, at, format!("loop in {what}"))
                    .with_help("detectors, hooks and rules run to completion within a tick: they may loop only with a static bound, `for i in 0..N` (N a constant, at most 65535) or `for x in list`; loop in a behaviour otherwise"),
            );
        }
        Err(Unbounded::Loop { at, via, site }) => {
            diags.push(
                Diagnostic::error(
                    Code::LoopInBounded,
                    site,
                    format!("this call reaches a loop, which {what} may not run"),
                )
                .with_label(at, "the loop")
                .with_note(format!("call chain: {}", names(syms, &via)))
                .with_help(
                    "detectors, hooks and rules may loop only with a static bound (`for i in 0..N`, `for x in list`); loop in a behaviour otherwise",
                ),
            );
        }
        Err(Unbounded::Recursion { cycle, via, site }) => {
            diags.push(
                Diagnostic::error(
                    Code::RecursionInBounded,
                    site,
                    format!("this call reaches recursion, which {what} may not run"),
                )
                .with_note(format!("cycle: {}", names(syms, &cycle)))
                .with_note(format!("call chain: {}", names(syms, &via)))
                .with_help("detectors, hooks and rules must be non-recursive so that their cost has a static bound"),
            );
        }
    }
}
