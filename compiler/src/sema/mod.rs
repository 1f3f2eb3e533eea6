//! Semantic analysis: everything between the tree and the code generator.
//!
//! The passes, in order:
//! 1. [`symbols`]: collect declarations (duplicates, sensors, resources);
//! 2. [`check`]: check every body (names, types, arity, placement);
//! 3. [`realtime`]: detectors, hooks and rule bodies must be loop-free and
//!    non-recursive; compute their static instruction bounds;
//! 4. [`priority`]: the rule priority graph, its cycles and numeric levels.

mod adoption;
pub mod check;
mod fires;
pub mod operators;
pub mod policy;
pub mod priority;
pub mod realtime;
pub mod symbols;

use crate::ast::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use check::{BodyChecker, BodyKind};
use rpl_bytecode::Type;
pub use symbols::{EventKind, Symbols};

/// One handler of a rule: the top handler first, then nested ones in
/// preorder.
#[derive(Clone, Debug, PartialEq)]
pub struct HandlerInfo {
    /// The event it handles, by index.
    pub event: u32,
    /// The enclosing handler, by index in the same rule; `None` for the top.
    pub parent: Option<u32>,
    /// Nesting depth: 0 for the top handler.
    pub depth: u32,
    /// Where it is in the source.
    pub span: Span,
}

/// A top-level EventRule, analysed.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleInfo {
    /// The event of its top handler.
    pub event: u32,
    /// Numeric priority: higher runs first and wins resources.
    pub level: u32,
    /// The rules it preempts with `>>`, by index.
    pub preempts: Vec<u32>,
    /// Its handlers in pre-order, the top handler first.
    pub handlers: Vec<HandlerInfo>,
    /// How many activations it may have live (`parallel(n)`).
    pub parallel: u16,
    /// What happens to an occurrence that finds them all live.
    pub overflow: rpl_bytecode::module::Overflow,
    /// Where it is in the source.
    pub span: Span,
}

/// What the real-time checks learned about bounded code. (Its static
/// bounds are counted on the bytecode: `rpl_bytecode::bound`.)
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bounds {
    /// Per script function: whether bounded code calls it (so that its
    /// loops must be the bounded kind).
    pub bounded_fns: Vec<bool>,
}

/// What the checks learned about a program, for the code generator.
#[derive(Clone, Debug, PartialEq)]
pub struct Analysis {
    /// Every declaration, by kind and index.
    pub symbols: Symbols,
    /// The type of every global, by index.
    pub global_types: Vec<Type>,
    /// Every rule, by index.
    pub rules: Vec<RuleInfo>,
    /// The static bounds of bounded code.
    pub bounds: Bounds,
    /// Every declaration and use of a local (`let`, parameter, binding,
    /// loop variable), as name resolution found them: an editor's
    /// definition, references and rename of locals.
    pub locals: Vec<check::LocalUse>,
}

/// Runs every check on `program`; returns the analysis and the findings.
pub fn analyse(program: &Program) -> (Analysis, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let mut locals = Vec::new();
    let syms = symbols::collect(program, &mut diags);

    let mut global_types: Vec<Type> = syms.globals.iter().map(|g| g.ty).collect();
    for item in &program.items {
        let Item::Global(g) = item else { continue };
        let Some(i) = g.id.get().map(|g| g.0) else {
            continue; // a duplicate, already reported
        };
        let declared = global_types[i as usize];
        if syms.globals[i as usize].ty_failed {
            global_types[i as usize] = Type::Int;
            continue;
        }
        let mut c = BodyChecker::new(&syms, &global_types, &mut diags, BodyKind::GlobalInit);
        c.init_of = Some(i);
        let got = if declared == Type::Unit {
            c.value(&g.init, None)
        } else {
            c.expect(&g.init, declared)
        };
        locals.append(&mut c.refs);
        if declared == Type::Unit {
            global_types[i as usize] = got.unwrap_or(Type::Int);
        }
    }

    let mut rules = Vec::new();
    for item in &program.items {
        match item {
            Item::Fn(f) => check_fn(&syms, &global_types, f, &mut diags, &mut locals),
            Item::Event(e) => {
                if let EventSource::Detector(body) = &e.source {
                    if let Some(ev) = e.id.get() {
                        let mut c = BodyChecker::new(
                            &syms,
                            &global_types,
                            &mut diags,
                            BodyKind::Detector(ev.0),
                        );
                        c.block(body);
                        locals.append(&mut c.refs);
                        if e.inputs.is_empty() {
                            diags.push(
                                    Diagnostic::error(
                                        Code::DetectorWithoutInputs,
                                        e.name.span,
                                        format!(
                                            "`@{}` reads no sensor, so its detector runs once, on tick 0",
                                            e.name.name
                                        ),
                                    )
                                    .with_help(format!(
                                        "list the sensors it reads: `@{} [sensor] {{ … }}`",
                                        e.name.name
                                    )),
                                );
                        }
                        if let Some(span) = fires::second_fire(body) {
                            diags.push(
                                    Diagnostic::error(
                                        Code::FireTwice,
                                        span,
                                        "this `fire` can run after another in the same detector run, where it is ignored",
                                    )
                                    .with_help("a run fires its event once: make the branches exclusive (`if … else`), or `return` after the first `fire`"),
                                );
                        }
                    }
                }
            }
            Item::Behaviour(b) => {
                // A duplicate's body is checked with the first's parameters.
                let params: Vec<(String, Type)> = match b.id.get().or(syms.behaviour(&b.name.name))
                {
                    Some(i) => syms.behaviours[i.ix()].params.clone(),
                    None => Vec::new(),
                };
                // Where each parameter is named (a duplicate's own list).
                let at = |i: usize| b.params.get(i).map_or(b.name.span, |p| p.name.span);
                let mut c = BodyChecker::new(&syms, &global_types, &mut diags, BodyKind::Behaviour);
                for (i, (n, t)) in params.iter().enumerate() {
                    c.param(n, at(i), *t);
                }
                c.block(&b.body);
                locals.append(&mut c.refs);
                let mut seen: Vec<HookKind> = Vec::new();
                for h in &b.hooks {
                    if seen.contains(&h.kind) {
                        diags.push(Diagnostic::error(
                            Code::Duplicate,
                            h.span,
                            format!("`on {}` is given twice", h.kind.name()),
                        ));
                    }
                    seen.push(h.kind);
                    let mut c = BodyChecker::new(&syms, &global_types, &mut diags, BodyKind::Hook);
                    for (i, (n, t)) in params.iter().enumerate() {
                        c.param(n, at(i), *t);
                    }
                    c.block(&h.body);
                    // The parameters were recorded with the main body.
                    locals.extend(c.refs.drain(..).filter(|r| r.at != r.decl));
                }
            }
            Item::Rule(r) => {
                let mut handlers = Vec::new();
                check_handler(
                    &syms,
                    &global_types,
                    &r.handler,
                    (None, 0, &[]),
                    &mut handlers,
                    (&mut diags, &mut locals),
                );
                let event = handlers.first().map_or(u32::MAX, |h: &HandlerInfo| h.event);
                let (parallel, overflow) = policy::of_rule(r, handlers.len() > 1, &mut diags);
                r.id.set(Some(RuleId(rules.len() as u32)));
                rules.push(RuleInfo {
                    event,
                    level: 0,
                    preempts: Vec::new(),
                    handlers,
                    parallel,
                    overflow,
                    span: r.span,
                });
            }
            Item::Sensor(_)
            | Item::Extern(_)
            | Item::Resource(_)
            | Item::Global(_)
            | Item::Type(_)
            | Item::Import(_)
            | Item::Enum(_)
            | Item::Error(_) => {}
        }
    }

    let bounds = realtime::check(program, &syms, &mut diags);
    adoption::check(program, &syms, &mut diags);
    priority::assign_levels(program, &syms, &mut rules, &mut diags);

    let analysis = Analysis {
        symbols: syms,
        global_types,
        rules,
        bounds,
        locals,
    };
    (analysis, diags)
}

fn check_fn(
    syms: &Symbols,
    globals: &[Type],
    f: &FnDecl,
    diags: &mut Vec<Diagnostic>,
    locals: &mut Vec<check::LocalUse>,
) {
    let Some(i) = f.id.get() else {
        return; // a duplicate, already reported
    };
    let info = &syms.fns[i.ix()];
    let mut c = BodyChecker::new(syms, globals, diags, BodyKind::Function(info.ret));
    for (p, t) in f.params.iter().zip(&info.params) {
        c.param(&p.name.name, p.name.span, *t);
    }
    c.block(&f.body);
    locals.append(&mut c.refs);
    if info.ret != Type::Unit && !always_returns(&f.body) {
        let end = Span::new(f.body.span.end as usize - 1, f.body.span.end as usize);
        diags.push(
            Diagnostic::error(
                Code::MissingReturn,
                end,
                format!(
                    "`{}` may reach its end without returning a `{}`",
                    f.name.name,
                    syms.types.borrow().name(info.ret)
                ),
            )
            .with_label(f.name.span, "declared here")
            .with_help("add a `return` on every path"),
        );
    }
}

/// Checks a handler (a rule's top handler or a nested one) and, through its
/// body, the handlers nested in it. Each handler body is a body of its own:
/// it runs when its event occurs, so it sees its own bindings, globals and
/// sensors, not the locals of the body around it.
/// `at`: the parent handler, the depth, and the names the enclosing
/// bodies bind, which this one does not see (for E0102's help).
fn check_handler(
    syms: &Symbols,
    globals: &[Type],
    h: &Handler,
    at: (Option<u32>, u32, &[String]),
    out: &mut Vec<HandlerInfo>,
    (diags, locals): (&mut Vec<Diagnostic>, &mut Vec<check::LocalUse>),
) {
    let (parent, depth, outer) = at;
    let ev = syms.expect_event(&h.event, diags);
    let outputs: Vec<(String, Type)> =
        ev.map_or(Vec::new(), |e| syms.events[e as usize].outputs.clone());
    if ev.is_some() && h.bindings.len() > outputs.len() {
        let extra = &h.bindings[outputs.len()..];
        diags.push(Diagnostic::error(
            Code::EventArity,
            extra[0].span.to(extra[extra.len() - 1].span),
            format!(
                "`@{}` carries {} value{}, but {} binding{} given",
                h.event.name,
                outputs.len(),
                if outputs.len() == 1 { "" } else { "s" },
                h.bindings.len(),
                if h.bindings.len() == 1 {
                    " is"
                } else {
                    "s are"
                }
            ),
        ));
    }
    let mut c = BodyChecker::new(syms, globals, diags, BodyKind::Rule);
    c.outer = outer.to_vec();
    for (i, b) in h.bindings.iter().enumerate() {
        let ty = outputs.get(i).map_or(Type::Int, |o| o.1);
        c.param(&b.name, b.span, ty);
    }
    if let Some(g) = &h.guard {
        c.cond(g);
    }
    c.block(&h.body);
    locals.append(&mut c.refs);
    let me = out.len() as u32;
    h.index.set(Some(me));
    out.push(HandlerInfo {
        event: ev.unwrap_or(u32::MAX),
        parent,
        depth,
        span: h.span,
    });
    // What this body binds, for the handlers inside it.
    let mut names = outer.to_vec();
    names.extend(h.bindings.iter().map(|b| b.name.clone()));
    names.extend(h.body.stmts.iter().filter_map(|s| match &s.kind {
        StmtKind::Let { name, .. } => Some(name.name.clone()),
        _ => None,
    }));
    for s in &h.body.stmts {
        if let StmtKind::Handler(inner) = &s.kind {
            check_handler(
                syms,
                globals,
                inner,
                (Some(me), depth + 1, &names),
                out,
                (&mut *diags, &mut *locals),
            );
        }
    }
    for s in &h.body.stmts {
        misplaced_handlers(s, diags);
    }
}

/// Handlers inside `if` or other blocks of a rule body are not allowed:
/// arming is static, decided by the rule's shape alone.
fn misplaced_handlers(s: &Stmt, diags: &mut Vec<Diagnostic>) {
    let mut blocks: Vec<&Block> = Vec::new();
    match &s.kind {
        StmtKind::If { arms, els } => {
            blocks.extend(arms.iter().map(|a| &a.1));
            blocks.extend(els.iter());
        }
        StmtKind::While { body, .. }
        | StmtKind::Loop(body)
        | StmtKind::For { body, .. }
        | StmtKind::When { body, .. } => blocks.push(body),
        _ => {}
    }
    for b in blocks {
        for inner in &b.stmts {
            if let StmtKind::Handler(h) = &inner.kind {
                diags.push(
                    Diagnostic::error(
                        Code::HandlerOutsideRule,
                        h.event.span,
                        "a nested handler must be directly in a rule or handler body",
                    )
                    .with_help("handlers are armed when their rule activates; use a `when` guard for conditions"),
                );
            }
            misplaced_handlers(inner, diags);
        }
    }
}

/// Whether every path through `b` ends in `return` (or never ends).
pub fn always_returns(b: &Block) -> bool {
    b.stmts.iter().any(|s| match &s.kind {
        StmtKind::Return(_) => true,
        StmtKind::If { arms, els: Some(e) } => {
            arms.iter().all(|a| always_returns(&a.1)) && always_returns(e)
        }
        // A `match` covers every variant (E0209), so one arm always runs.
        StmtKind::Match { arms, .. } => arms.iter().all(|a| always_returns(&a.body)),
        StmtKind::Loop(body) => !breaks(body),
        _ => false,
    })
}

/// Whether `b` contains a `break` for the loop around it.
fn breaks(b: &Block) -> bool {
    b.stmts.iter().any(|s| match &s.kind {
        StmtKind::Break => true,
        StmtKind::If { arms, els } => {
            arms.iter().any(|a| breaks(&a.1)) || els.as_ref().is_some_and(breaks)
        }
        StmtKind::Match { arms, .. } => arms.iter().any(|a| breaks(&a.body)),
        StmtKind::When { body, .. } => breaks(body),
        _ => false,
    })
}
