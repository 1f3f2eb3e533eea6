//! Code generation: a checked program to a [`Module`].
//!
//! Script functions keep their checker index as their function index, so a
//! call needs no lookup; detectors, behaviour bodies, hooks and handlers
//! follow. Functions reachable from bounded bodies are marked bounded, and
//! every bounded function's instruction bound is computed on the emitted
//! code (`rpl_bytecode::bound`), the same way the verifier checks it.

mod fold;
mod func;
mod fuse;
mod hoist;
mod relayout;
mod step;
mod switch;
mod unpack;

use crate::ast::{self, FnDecl, Handler, HookKind, Item, Program, StmtKind};
use crate::diagnostic::{Code, Diagnostic};
use crate::sema::Analysis;
use crate::span::Span;
use func::FnGen;
use rpl_bytecode::instr::Instr;
use rpl_bytecode::module::*;
use rpl_bytecode::Type;
use rpl_stdlib::{NativeId, Params};
use std::collections::BTreeMap;

pub use fold::fold;

/// Builds the module of a program that checked without errors.
///
/// # Errors
/// A body too large for the format (`E0014`), or a global whose constant
/// initializer faults (`E0206`).
pub fn generate(
    program: &Program,
    analysis: &Analysis,
    source: &str,
    source_name: &str,
) -> Result<Module, Vec<Diagnostic>> {
    // A body that fits 256 registers only without its loops' constants in
    // registers of their own still compiles: without them.
    match generate_with(program, analysis, source, source_name, true) {
        Err((_, true)) => generate_with(program, analysis, source, source_name, false),
        other => other,
    }
    .map_err(|(errors, _)| errors)
}

/// [`generate`], with or without loop constants in registers; an error
/// says whether a body ran out of registers with them.
fn generate_with(
    program: &Program,
    analysis: &Analysis,
    source: &str,
    source_name: &str,
    hoist: bool,
) -> Result<Module, (Vec<Diagnostic>, bool)> {
    let mut g = ModuleGen {
        analysis,
        line_starts: std::iter::once(0)
            .chain(source.match_indices('\n').map(|(i, _)| i + 1))
            .collect(),
        consts: Vec::new(),
        const_ix: BTreeMap::new(),
        natives: Vec::new(),
        native_ix: BTreeMap::new(),
        sites: 0,
        funcs: Vec::new(),
        errors: Vec::new(),
        hoist,
        out_of_registers: false,
    };
    let syms = &analysis.symbols;

    // Script functions first, at their checker index.
    let mut fn_decls: Vec<Option<&FnDecl>> = vec![None; syms.fns.len()];
    for item in &program.items {
        if let Item::Fn(f) = item {
            if let Some(i) = f.id.get() {
                fn_decls[i.ix()] = Some(f);
            }
        }
    }
    for (i, decl) in fn_decls.iter().enumerate() {
        let info = &syms.fns[i];
        let mut fg = FnGen::new(
            &mut g,
            info.name.clone(),
            FuncKind::Plain { bounded: false },
            &info.params,
            info.ret,
        );
        fg.bounded = fg.m.fn_is_bounded(i as u32);
        if let Some(d) = decl {
            fg.name_params(d.params.iter().map(|p| p.name.name.as_str()));
            fg.block(&d.body);
        }
        let (f, err, _) = fg.finish();
        g.push_func(f, err);
    }

    // Events, with their detectors.
    let mut events: Vec<EventDef> = syms
        .events
        .iter()
        .map(|e| EventDef {
            name: e.name.clone(),
            outputs: e.outputs.clone(),
            source: match e.kind {
                crate::sema::EventKind::Every(p, None) => EventSource::Every { period_us: p },
                crate::sema::EventKind::Every(p, Some(from)) => EventSource::EveryFrom {
                    period_us: p,
                    from_us: from,
                },
                crate::sema::EventKind::At(t) => EventSource::At { time_us: t },
                _ => EventSource::None,
            },
        })
        .collect();
    for item in &program.items {
        let Item::Event(e) = item else { continue };
        let ast::EventSource::Detector(body) = &e.source else {
            continue;
        };
        let Some(ev) = e.id.get() else {
            continue;
        };
        let mut fg = FnGen::new(
            &mut g,
            format!("@{}.detector", e.name.name),
            FuncKind::Detector,
            &[],
            Type::Unit,
        );
        fg.fire_event = ix16(ev.0);
        fg.block(body);
        let (f, err, _) = fg.finish();
        let func = g.push_func(f, err);
        events[ev.ix()].source = EventSource::Detector {
            func,
            inputs: syms.events[ev.ix()].inputs.clone(),
        };
    }

    // Behaviours and their hooks.
    let mut behaviours = Vec::new();
    for item in &program.items {
        let Item::Behaviour(b) = item else { continue };
        let Some(bi) = b.id.get() else {
            continue;
        };
        let info = &syms.behaviours[bi.ix()];
        let params: Vec<Type> = info.params.iter().map(|p| p.1).collect();
        let mut fg = FnGen::new(
            &mut g,
            format!("${}", b.name.name),
            FuncKind::Behaviour,
            &params,
            Type::Unit,
        );
        fg.name_params(info.params.iter().map(|p| p.0.as_str()));
        fg.block(&b.body);
        let (f, err, _) = fg.finish();
        let body = g.push_func(f, err);
        let mut hooks = Hooks::default();
        for h in &b.hooks {
            let mut fg = FnGen::new(
                &mut g,
                format!("${}.on_{}", b.name.name, h.kind.name()),
                FuncKind::Hook,
                &params,
                Type::Unit,
            );
            fg.name_params(info.params.iter().map(|p| p.0.as_str()));
            fg.block(&h.body);
            let (f, err, _) = fg.finish();
            let fi = g.push_func(f, err);
            match h.kind {
                HookKind::Suspend => hooks.on_suspend = Some(fi),
                HookKind::Resume => hooks.on_resume = Some(fi),
                HookKind::Quit => hooks.on_quit = Some(fi),
            }
        }
        behaviours.push(BehaviourDef {
            name: info.name.clone(),
            params: info.params.clone(),
            uses: info.uses.clone(),
            body,
            hooks,
            instances: info.instances,
        });
    }

    // Rules, at the checker's index, and their handlers at theirs
    // (preorder): each declaration carries both.
    let mut rules: Vec<Option<RuleDef>> = vec![None; analysis.rules.len()];
    for item in &program.items {
        let Item::Rule(decl) = item else { continue };
        let Some(ri) = decl.id.get() else {
            g.internal(decl.span, "a rule without its index");
            continue;
        };
        let info = &analysis.rules[ri.ix()];
        let mut funcs: Vec<Option<u32>> = vec![None; info.handlers.len()];
        handler_funcs(&mut g, ri.0, &decl.handler, &mut funcs);
        let mut handlers = Vec::with_capacity(funcs.len());
        for (h, func) in info.handlers.iter().zip(funcs) {
            let Some(func) = func else {
                g.internal(h.span, "a handler without its function");
                continue;
            };
            handlers.push(HandlerDef {
                event: h.event,
                parent: h.parent,
                func,
            });
        }
        rules[ri.ix()] = Some(RuleDef {
            level: info.level,
            preempts: info.preempts.clone(),
            handlers,
            parallel: info.parallel,
            overflow: info.overflow,
        });
    }
    let rules: Vec<RuleDef> = rules.into_iter().flatten().collect();

    // Globals: constant initial values, each within a size (a constant is
    // stored whole: see `fold::MAX_CONST_VALUES`).
    let mut globals: Vec<GlobalDef> = Vec::new();
    let mut by_name: BTreeMap<String, (usize, u64)> = BTreeMap::new();
    for item in &program.items {
        let Item::Global(d) = item else { continue };
        let Some(i) = d.id.get() else {
            continue;
        };
        // Constants declared earlier, by global index.
        let earlier = |g: u32| {
            let info = syms.globals.get(g as usize)?;
            if !info.is_const {
                return None;
            }
            by_name.get(&info.name).copied()
        };
        // A constant before it that failed was reported already: this one
        // then fails without a second error.
        let failed_before = core::cell::Cell::new(false);
        let known = |g: u32| {
            let found = earlier(g).map(|(k, _)| globals[k].init.clone());
            if found.is_none() && syms.globals.get(g as usize).is_some_and(|x| x.is_const) {
                failed_before.set(true);
            }
            found
        };
        let size = |g: u32| earlier(g).map_or(0, |(_, n)| n);
        let budget = core::cell::Cell::new(crate::codegen::fold::MAX_CONST_VALUES);
        match crate::codegen::fold::fold_within(&d.init, &known, &size, &budget) {
            Some(init) => {
                let n = crate::codegen::fold::values_of(&init);
                by_name.insert(d.name.name.clone(), (globals.len(), n));
                globals.push(GlobalDef {
                    name: d.name.name.clone(),
                    ty: analysis.global_types[i.ix()],
                    init,
                });
            }
            None if failed_before.get() => {}
            None if budget.get() == 0 => g.errors.push(
                Diagnostic::error(
                    Code::ConstFault,
                    d.init.span,
                    format!(
                        "this constant is too large: it holds more than {} values",
                        crate::codegen::fold::MAX_CONST_VALUES
                    ),
                )
                .with_help("a constant is stored whole, each copy of a record or list in it counted again; make it a `var` set by code, or smaller"),
            ),
            None => g.errors.push(
                Diagnostic::error(
                    Code::ConstFault,
                    d.init.span,
                    "this constant cannot be computed: it overflows or divides by zero",
                )
                .with_help("integers are 64-bit and checked; a division by zero is a fault"),
            ),
        }
    }

    mark_bounded(&mut g.funcs);
    let mut module = Module {
        source_name: source_name.to_owned(),
        files: Vec::new(),
        types: syms.types.borrow().defs.clone(),
        consts: g.consts,
        funcs: g.funcs,
        natives: g.natives,
        externs: syms
            .externs
            .iter()
            .map(|x| ExternDef {
                name: x.name.clone(),
                params: x.params.clone(),
                ret: x.ret,
                is_async: x.is_async,
            })
            .collect(),
        sensors: syms
            .sensors
            .iter()
            .map(|s| SensorDef {
                name: s.name.clone(),
                ty: s.ty,
            })
            .collect(),
        resources: syms.resources.iter().map(|r| r.0.clone()).collect(),
        globals,
        events,
        behaviours,
        rules,
        sites: g.sites as u32,
    };
    match rpl_bytecode::bound::compute_all(&module) {
        Ok(bounds) => {
            for (f, b) in module.funcs.iter_mut().zip(bounds) {
                f.bound = b;
            }
        }
        Err(e) => g.errors.push(Diagnostic::error(
            Code::Internal,
            Span::default(),
            format!("internal error: a bounded body has no static bound ({e:?}); please report it"),
        )),
    }
    if g.errors.is_empty() {
        Ok(module)
    } else {
        Err((g.errors, g.out_of_registers))
    }
}

/// Generates `h` and the handlers inside it, each into `out` at the index
/// the checker gave it.
fn handler_funcs(g: &mut ModuleGen, rule: u32, h: &Handler, out: &mut [Option<u32>]) {
    let analysis = g.analysis;
    let Some(slot) = h.index.get().filter(|&i| (i as usize) < out.len()) else {
        g.internal(h.span, "a handler without its index");
        return;
    };
    let info = &analysis.rules[rule as usize].handlers[slot as usize];
    let params: Vec<Type> = analysis
        .symbols
        .events
        .get(info.event as usize)
        .map(|e| {
            e.outputs
                .iter()
                .map(|o| o.1)
                .take(h.bindings.len())
                .collect()
        })
        .unwrap_or_default();
    let name = format!("#{rule}.{slot}@{}", h.event.name);
    let mut fg = FnGen::new(g, name, FuncKind::Handler, &params, Type::Bool);
    fg.name_params(h.bindings.iter().map(|b| b.name.as_str()));
    fg.handler(h);
    let (f, err, _) = fg.finish();
    out[slot as usize] = Some(g.push_func(f, err));
    for s in &h.body.stmts {
        if let StmtKind::Handler(inner) = &s.kind {
            handler_funcs(g, rule, inner, out);
        }
    }
}

/// Marks every plain function that a bounded function calls as bounded.
fn mark_bounded(funcs: &mut [Func]) {
    let mut work: Vec<usize> = (0..funcs.len())
        .filter(|&i| funcs[i].kind.is_bounded())
        .collect();
    while let Some(f) = work.pop() {
        let callees: Vec<usize> = funcs[f]
            .code
            .iter()
            .filter_map(|i| match i {
                Instr::Call { f, .. } => Some(f.0 as usize),
                _ => None,
            })
            .collect();
        for c in callees {
            if let Some(FuncKind::Plain { bounded: false }) = funcs.get(c).map(|x| x.kind) {
                funcs[c].kind = FuncKind::Plain { bounded: true };
                work.push(c);
            }
        }
    }
}

/// Module-wide state while generating.
pub(crate) struct ModuleGen<'a> {
    analysis: &'a Analysis,
    line_starts: Vec<usize>,
    consts: Vec<Const>,
    const_ix: BTreeMap<ConstKey, u16>,
    natives: Vec<NativeImport>,
    native_ix: BTreeMap<NativeId, u16>,
    sites: u16,
    funcs: Vec<Func>,
    errors: Vec<Diagnostic>,
    /// Whether loops keep their constants in registers (`hoist.rs`).
    hoist: bool,
    /// A body ran out of registers while loops kept constants: the module
    /// is generated again without (`generate`).
    out_of_registers: bool,
}

/// Constants are shared by value; floats by their bits, so `0.0` and
/// `-0.0` stay apart.
#[derive(Clone, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum ConstKey {
    Int(i64),
    Float(u64),
    Str(String),
    Agg(u16, Vec<ConstKey>),
}

impl ConstKey {
    pub(super) fn of(c: &Const) -> ConstKey {
        match c {
            Const::Int(i) => ConstKey::Int(*i),
            Const::Float(x) => ConstKey::Float(x.to_bits()),
            Const::Str(s) => ConstKey::Str(s.clone()),
            Const::Agg(t, items) => ConstKey::Agg(*t, items.iter().map(ConstKey::of).collect()),
        }
    }
}

impl ModuleGen<'_> {
    fn push_func(&mut self, f: Func, err: Option<Diagnostic>) -> u32 {
        if let Some(e) = err {
            self.errors.push(e);
        }
        self.funcs.push(f);
        (self.funcs.len() - 1) as u32
    }

    /// 1-based line of a span's start.
    pub(crate) fn line_of(&self, span: Span) -> u32 {
        self.line_starts
            .partition_point(|&s| s <= span.start as usize) as u32
    }

    pub(crate) fn konst(&mut self, c: Const) -> u16 {
        let key = ConstKey::of(&c);
        if let Some(&k) = self.const_ix.get(&key) {
            return k;
        }
        if self.consts.len() >= u16::MAX as usize {
            self.errors.push(Diagnostic::error(
                Code::TooLarge,
                Span::default(),
                "more than 65535 distinct constants",
            ));
            return 0;
        }
        let k = ix16(self.consts.len());
        self.consts.push(c);
        self.const_ix.insert(key, k);
        k
    }

    pub(crate) fn native(&mut self, id: NativeId) -> u16 {
        if let Some(&n) = self.native_ix.get(&id) {
            return n;
        }
        let sig = &rpl_stdlib::NATIVES[id.0 as usize];
        let (params, variadic) = match sig.params {
            Params::Fixed(p) => (p.to_vec(), false),
            Params::Variadic => (Vec::new(), true),
        };
        let n = ix16(self.natives.len());
        self.natives.push(NativeImport {
            name: sig.name.to_owned(),
            params,
            ret: sig.ret,
            variadic,
        });
        self.native_ix.insert(id, n);
        n
    }

    /// A fault in the compiler itself (E0015): reported, never compiled
    /// into a wrong index.
    pub(crate) fn internal(&mut self, span: Span, what: &str) {
        self.errors.push(Diagnostic::error(
            Code::Internal,
            span,
            format!("internal error: {what}; please report it"),
        ));
    }

    pub(crate) fn new_site(&mut self) -> u16 {
        self.sites += 1;
        self.sites - 1
    }

    /// Whether script function `f` must have a static bound.
    pub(crate) fn fn_is_bounded(&self, f: u32) -> bool {
        self.analysis
            .bounds
            .bounded_fns
            .get(f as usize)
            .copied()
            .unwrap_or(false)
    }

    pub(crate) fn global_type(&self, g: u32) -> Type {
        self.analysis
            .global_types
            .get(g as usize)
            .copied()
            .unwrap_or(Type::Int)
    }
}

/// A table index as an instruction operand. A table past the format's
/// 16-bit limit makes the whole program an error (`format_limits` in
/// lib.rs checks the finished module), so an index that does not fit
/// saturates here and is never run, instead of wrapping onto another entry.
pub(crate) fn ix16(n: impl TryInto<u16>) -> u16 {
    n.try_into().unwrap_or(u16::MAX)
}
