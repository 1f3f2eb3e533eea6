//! Real-time checks: detectors, hooks and rule bodies run to completion
//! inside a tick, so they must be loop-free and non-recursive, through any
//! functions they call. Each gets a static bound on the operations it runs,
//! the input to the latency guarantee.
//!
//! The bound is counted on the tree, in *operations*: one per expression
//! node, one per statement, one per branch taken, plus the bound of every
//! function called (see `spec/semantics.md`, "Static bounds"). An `if`
//! costs its conditions plus its most expensive arm.

use super::symbols::Symbols;
use super::{Bounds, RuleInfo};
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
    Done(Result<u64, Unbounded>),
}

struct Bounder<'a> {
    syms: &'a Symbols,
    fns: Vec<Option<&'a FnDecl>>,
    memo: Vec<State>,
    stack: Vec<u32>,
}

type Cost = Result<u64, Unbounded>;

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
                    return Ok(1);
                };
                self.memo[f as usize] = State::Active;
                self.stack.push(f);
                let r = self.block(&decl.body).map(|c| c.saturating_add(1));
                self.stack.pop();
                self.memo[f as usize] = State::Done(r.clone());
                r
            }
        }
    }

    fn block(&mut self, b: &Block) -> Cost {
        let mut total = 0u64;
        for s in &b.stmts {
            total = total.saturating_add(self.stmt(s)?);
        }
        Ok(total)
    }

    fn stmt(&mut self, s: &Stmt) -> Cost {
        Ok(match &s.kind {
            StmtKind::Let { init, .. } => 1 + self.expr(init)?,
            StmtKind::Assign { target, value, .. } => {
                (1 + self.expr(target)?).saturating_add(self.expr(value)?)
            }
            StmtKind::Expr(e) => self.expr(e)?,
            StmtKind::If { arms, els } => {
                let mut conds = 0u64;
                let mut worst = match els {
                    Some(b) => self.block(b)?,
                    None => 0,
                };
                for (c, body) in arms {
                    conds = conds.saturating_add(1 + self.expr(c)?);
                    worst = worst.max(self.block(body)?);
                }
                conds.saturating_add(worst)
            }
            StmtKind::For {
                start, end, body, ..
            } if static_trips(self.syms, start, end).is_some() => {
                let trips = static_trips(self.syms, start, end).unwrap_or(0);
                let pass = self.block(body)?.saturating_add(1);
                (1 + self.expr(start)? + self.expr(end)?).saturating_add(pass.saturating_mul(trips))
            }
            StmtKind::ForEach { list, body, .. } => {
                let cap = self
                    .syms
                    .types
                    .borrow()
                    .elem(list.ty.get())
                    .map_or(0, |x| x.1);
                let pass = self.block(body)?.saturating_add(2);
                (1 + self.expr(list)?).saturating_add(pass.saturating_mul(cap.into()))
            }
            StmtKind::Match { scrutinee, arms } => {
                let mut worst = 0u64;
                for a in arms {
                    worst = worst.max(self.block(&a.body)?);
                }
                (1 + self.expr(scrutinee)?)
                    .saturating_add(arms.len() as u64)
                    .saturating_add(worst)
            }
            StmtKind::While { .. } | StmtKind::Loop(_) | StmtKind::For { .. } => {
                let keyword = match s.kind {
                    StmtKind::While { .. } => 5,
                    StmtKind::Loop(_) => 4,
                    _ => 3,
                };
                let at = Span::new(s.span.start as usize, s.span.start as usize + keyword);
                return Err(Unbounded::Loop {
                    at,
                    via: Vec::new(),
                    site: s.span,
                });
            }
            StmtKind::Break | StmtKind::Continue => 1,
            StmtKind::Return(e) => 1 + e.as_ref().map_or(Ok(0), |e| self.expr(e))?,
            StmtKind::Wait(e) | StmtKind::WaitUntil(e) => 1 + self.expr(e)?,
            StmtKind::Emit { args, .. } | StmtKind::Op { args, .. } | StmtKind::Fire(args) => {
                1 + self.exprs(args)?
            }
            StmtKind::When { cond, body } => {
                (1 + self.expr(cond)?).saturating_add(self.block(body)?)
            }
            StmtKind::Handler(_) | StmtKind::Error => 0,
        })
    }

    fn exprs(&mut self, es: &[Expr]) -> Cost {
        let mut total = 0u64;
        for e in es {
            total = total.saturating_add(self.expr(e)?);
        }
        Ok(total)
    }

    fn expr(&mut self, e: &Expr) -> Cost {
        Ok(match &e.kind {
            ExprKind::Int(_)
            | ExprKind::Float(_)
            | ExprKind::Bool(_)
            | ExprKind::Str(_)
            | ExprKind::Duration(_)
            | ExprKind::TimeOfDay(_)
            | ExprKind::Name(..)
            | ExprKind::Error => 1,
            ExprKind::Variant(..) => 1,
            ExprKind::Unary(_, a) | ExprKind::Field(a, ..) => 1 + self.expr(a)?,
            ExprKind::Index(a, i) => (1 + self.expr(a)?).saturating_add(self.expr(i)?),
            ExprKind::Method(a, _, args) => (1 + self.expr(a)?).saturating_add(self.exprs(args)?),
            ExprKind::List(items) => 1 + self.exprs(items)?,
            ExprKind::Within {
                call,
                deadline,
                fallback,
            } => {
                let f = fallback.as_ref().map_or(Ok(0), |f| self.expr(f))?;
                (1 + self.expr(call)?)
                    .saturating_add(self.expr(deadline)?)
                    .saturating_add(f)
            }
            ExprKind::Record(_, fields) => {
                let mut total = 1u64;
                for f in fields {
                    total = total.saturating_add(self.expr(&f.value)?);
                }
                total
            }
            ExprKind::Binary(_, a, b) => (1 + self.expr(a)?).saturating_add(self.expr(b)?),
            ExprKind::Call(_, args, target) => {
                let callee = match target.get() {
                    CallTarget::Fn(f) => self.fn_bound(f).map_err(|u| u.called(f, e.span))?,
                    _ => 0,
                };
                (1 + self.exprs(args)?).saturating_add(callee)
            }
        })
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

/// Checks every bounded body and returns the bounds; fills in each rule
/// handler's bound.
pub fn check(
    program: &Program,
    syms: &Symbols,
    rules: &mut [RuleInfo],
    diags: &mut Vec<Diagnostic>,
) -> Bounds {
    let mut fns: Vec<Option<&FnDecl>> = vec![None; syms.fns.len()];
    for item in &program.items {
        if let Item::Fn(f) = item {
            if let Some(i) = syms.function(&f.name.name) {
                if syms.fns[i as usize].span == f.name.span {
                    fns[i as usize] = Some(f);
                }
            }
        }
    }
    let mut b = Bounder {
        syms,
        memo: vec![State::Todo; fns.len()],
        fns,
        stack: Vec::new(),
    };
    let mut bounds = Bounds::default();
    let mut rule_ix = 0usize;
    for item in &program.items {
        match item {
            Item::Event(e) => {
                let EventSource::Detector(body) = &e.source else {
                    continue;
                };
                let Some(ev) = syms.event(&e.name.name) else {
                    continue;
                };
                let what = format!("the detector of `@{}`", e.name.name);
                let bound = report(syms, b.block(body), &what, diags);
                bounds.detectors.push((ev, bound));
            }
            Item::Behaviour(beh) => {
                let Some(bi) = syms.behaviour(&beh.name.name) else {
                    continue;
                };
                for h in &beh.hooks {
                    let what = format!("the `on {}` hook of `${}`", h.kind.name(), beh.name.name);
                    let bound = report(syms, b.block(&h.body), &what, diags);
                    bounds.hooks.push((bi, h.kind, bound));
                }
            }
            Item::Rule(r) => {
                let mut out = Vec::new();
                handler_bounds(&mut b, syms, &r.handler, &mut out, diags);
                if let Some(info) = rules.get_mut(rule_ix) {
                    for (h, bound) in info.handlers.iter_mut().zip(out) {
                        h.bound = bound;
                    }
                }
                rule_ix += 1;
            }
            _ => {}
        }
    }
    bounds.bounded_fns = b.memo.iter().map(|m| !matches!(m, State::Todo)).collect();
    bounds
}

/// Bounds of a handler and its nested handlers, in preorder.
fn handler_bounds(
    b: &mut Bounder,
    syms: &Symbols,
    h: &Handler,
    out: &mut Vec<u64>,
    diags: &mut Vec<Diagnostic>,
) {
    let guard = h.guard.as_ref().map_or(Ok(0), |g| b.expr(g));
    let cost = guard.and_then(|g| Ok(g.saturating_add(b.block(&h.body)?)));
    let what = format!("a rule on `@{}`", h.event.name);
    out.push(report(syms, cost, &what, diags));
    for s in &h.body.stmts {
        if let StmtKind::Handler(inner) = &s.kind {
            handler_bounds(b, syms, inner, out, diags);
        }
    }
}

fn names(syms: &Symbols, fns: &[u32]) -> String {
    fns.iter()
        .map(|&f| syms.fns.get(f as usize).map_or("?", |i| i.name.as_str()))
        .collect::<Vec<_>>()
        .join(" → ")
}

/// The bound, or 0 after reporting why there is none.
fn report(syms: &Symbols, cost: Cost, what: &str, diags: &mut Vec<Diagnostic>) -> u64 {
    match cost {
        Ok(c) => c,
        Err(Unbounded::Loop { at, via, .. }) if via.is_empty() => {
            diags.push(
                Diagnostic::error(Code::LoopInBounded, at, format!("loop in {what}"))
                    .with_help("detectors, hooks and rules run to completion within a tick: they may loop only with a static bound, `for i in 0..N` (N a constant, at most 65535) or `for x in list`; loop in a behaviour otherwise"),
            );
            0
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
            0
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
            0
        }
    }
}
