//! The verifier. Every module passes it before it runs, whether it came
//! from a file or from the compiler. A [`Verified`] module can never make
//! the VM panic, index out of bounds, or run a bounded body for more than
//! its declared bound; `spec/bytecode.md` lists the rules, and each has a
//! test on a hand-broken module.
#[allow(unused_imports)]
use crate::prelude::*;

use alloc::sync::Arc;
use core::fmt;
use rpl_bytecode::bound::{compute_all, BoundError};
use rpl_bytecode::flow;
use rpl_bytecode::instr::{Instr, Operand, Place, RegKind};
use rpl_bytecode::module::*;
use rpl_bytecode::{Type, TypeDef, Value};

/// The rule a module broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rule {
    /// Event 0 must be the built-in `Fault(behaviour: string, message: string)`.
    FaultEvent,
    /// An index into a table is out of range.
    Index,
    /// A register operand is outside the frame.
    Register,
    /// A jump lands outside the function.
    Jump,
    /// A function's code is empty or can run off its end.
    FallsOffEnd,
    /// A frame is smaller than its parameters or larger than 256 registers,
    /// or an argument window does not fit the frame.
    FrameSize,
    /// An instruction appears in a kind of function that may not use it.
    Placement,
    /// An operand register holds the wrong kind of value, or one not
    /// written on every path.
    OperandType,
    /// A table refers to a function of the wrong kind or signature.
    Signature,
    /// A rule's handler tree is malformed.
    HandlerTree,
    /// A bounded function has no bound, or not the one declared.
    Bound,
    /// A timer period or time of day is out of range.
    Timer,
    /// A global's initial value does not fit its type.
    GlobalInit,
    /// Two entries of one table share a name.
    DuplicateName,
    /// A native the module imports is not in this VM's standard library.
    UnknownNative,
    /// The module is larger than the verifier accepts.
    TooLarge,
}

impl Rule {
    /// What the rule requires, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Rule::FaultEvent => {
                "event 0 must be the built-in Fault(behaviour: string, message: string)"
            }
            Rule::Index => "table index out of range",
            Rule::Register => "register outside the frame",
            Rule::Jump => "jump target outside the function",
            Rule::FallsOffEnd => "code is empty or runs off its end",
            Rule::FrameSize => "frame size or argument window out of range",
            Rule::Placement => "instruction not allowed in this kind of function",
            Rule::OperandType => "operand of the wrong type, or not initialized on every path",
            Rule::Signature => "table entry and function disagree on kind or signature",
            Rule::HandlerTree => "malformed handler tree",
            Rule::Bound => "bounded function without the declared static bound",
            Rule::Timer => "timer out of range",
            Rule::GlobalInit => "global initial value does not fit its type",
            Rule::DuplicateName => "two table entries share a name",
            Rule::UnknownNative => "native not in this standard library",
            Rule::TooLarge => "module too large to verify",
        }
    }
}

/// Why a module was rejected, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VerifyError {
    /// The rule broken.
    pub rule: Rule,
    /// The function and instruction, when the problem is in code.
    pub func: Option<u32>,
    /// The instruction, by index, when the rule is about one.
    pub pc: Option<u32>,
    /// What exactly is wrong.
    pub detail: String,
}

impl fmt::Display for VerifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.rule.describe())?;
        match (self.func, self.pc) {
            (Some(func), Some(pc)) => write!(f, " (function {func}, pc {pc})")?,
            (Some(func), None) => write!(f, " (function {func})")?,
            _ => {}
        }
        if !self.detail.is_empty() {
            write!(f, ": {}", self.detail)?;
        }
        Ok(())
    }
}

impl core::error::Error for VerifyError {}

/// A module that passed the verifier, with its constants as values and its
/// natives resolved. Cheap to clone.
#[derive(Clone, Debug)]
pub struct Verified {
    inner: Arc<VerifiedInner>,
}

#[derive(Debug)]
struct VerifiedInner {
    module: Module,
    consts: Vec<Value>,
    natives: Vec<rpl_stdlib::NativeId>,
    /// Per function, the most registers of it or any function it can call.
    reach_regs: Vec<u16>,
}

impl Verified {
    /// The module that was verified.
    pub fn module(&self) -> &Module {
        &self.inner.module
    }

    /// Constant `k` as a value. Verified code only asks for constants that
    /// exist.
    pub fn constant(&self, k: u16) -> &Value {
        &self.inner.consts[k as usize]
    }

    /// An identity of this program, the same for every clone of it, for
    /// checking that a thread runs on the program it was made for.
    pub(crate) fn id(&self) -> usize {
        Arc::as_ptr(&self.inner) as usize
    }

    /// The most registers that function `func`, or any function it can
    /// reach by calls, uses: a thread started there never needs a wider
    /// register window (`interp::window`).
    pub(crate) fn reach_regs(&self, func: u32) -> u16 {
        self.inner
            .reach_regs
            .get(func as usize)
            .copied()
            .unwrap_or(u16::MAX)
    }

    /// The stdlib native each module native import resolved to.
    pub fn native_ids(&self) -> &[rpl_stdlib::NativeId] {
        &self.inner.natives
    }
}

/// The largest `instructions × registers` of one function the type check
/// accepts (its working memory).
pub const MAX_VERIFY_CELLS: usize = 1 << 24;

fn err(rule: Rule, func: Option<u32>, pc: Option<u32>, detail: impl Into<String>) -> VerifyError {
    VerifyError {
        rule,
        func,
        pc,
        detail: detail.into(),
    }
}

/// Verifies `module`.
///
/// # Errors
/// The first broken rule found.
pub fn verify(module: Module) -> Result<Verified, VerifyError> {
    verify_counting(module).0
}

/// [`verify`], and the instructions its type check walked (each
/// reachable instruction once, plus loop bodies again when their entry
/// changes): the figure the verifier's near-linear time is tested on.
pub fn verify_counting(module: Module) -> (Result<Verified, VerifyError>, u64) {
    let mut steps = 0;
    let r = verify_inner(module, &mut steps);
    (r, steps)
}

fn verify_inner(module: Module, steps: &mut u64) -> Result<Verified, VerifyError> {
    let m = &module;
    check_tables(m)?;
    let natives = resolve_natives(m)?;
    for (i, f) in m.funcs.iter().enumerate() {
        *steps += check_func(m, i as u32, f)?;
    }
    let bounds = compute_all(m).map_err(|e| match e {
        BoundError::BackwardJump { func, pc }
        | BoundError::Blocks { func, pc }
        | BoundError::BadControl { func, pc } => {
            err(Rule::Bound, Some(func), Some(pc), format!("{e:?}"))
        }
        BoundError::CallsUnbounded { func, pc, .. } => {
            err(Rule::Bound, Some(func), Some(pc), format!("{e:?}"))
        }
        BoundError::Recursive { func } | BoundError::Overflow { func } => {
            err(Rule::Bound, Some(func), None, format!("{e:?}"))
        }
    })?;
    for (i, (f, b)) in m.funcs.iter().zip(bounds).enumerate() {
        if f.kind.is_bounded() && f.bound != b {
            return Err(err(
                Rule::Bound,
                Some(i as u32),
                None,
                format!("declares bound {} but its code allows {b}", f.bound),
            ));
        }
    }
    let consts = m.consts.iter().map(|c| c.value(&m.types)).collect();
    let reach_regs = reach_regs(m);
    Ok(Verified {
        inner: Arc::new(VerifiedInner {
            module,
            consts,
            natives,
            reach_regs,
        }),
    })
}

/// Per function, the most registers of it and of every function its calls
/// reach (a fixed point over the call graph; recursion is a cycle in it).
fn reach_regs(m: &Module) -> Vec<u16> {
    let callees: Vec<Vec<usize>> = m
        .funcs
        .iter()
        .map(|f| {
            f.code
                .iter()
                .filter_map(|i| match i {
                    Instr::Call { f, .. } => Some(f.0 as usize),
                    _ => None,
                })
                .collect()
        })
        .collect();
    let mut reach: Vec<u16> = m.funcs.iter().map(|f| f.regs).collect();
    let mut changed = true;
    while changed {
        changed = false;
        for (f, calls) in callees.iter().enumerate() {
            let most = calls
                .iter()
                .filter_map(|&g| reach.get(g).copied())
                .fold(reach[f], u16::max);
            if most > reach[f] {
                reach[f] = most;
                changed = true;
            }
        }
    }
    reach
}

fn resolve_natives(m: &Module) -> Result<Vec<rpl_stdlib::NativeId>, VerifyError> {
    m.natives
        .iter()
        .map(|n| {
            let found = if n.variadic {
                rpl_stdlib::overloads(&n.name)
                    .find(|(_, s)| matches!(s.params, rpl_stdlib::Params::Variadic))
            } else {
                rpl_stdlib::lookup(&n.name, &n.params)
                    .filter(|(_, s)| !matches!(s.params, rpl_stdlib::Params::Variadic))
            };
            match found {
                Some((id, sig)) if sig.ret == n.ret => Ok(id),
                _ => Err(err(
                    Rule::UnknownNative,
                    None,
                    None,
                    format!("`{}`{:?} -> {}", n.name, n.params, n.ret),
                )),
            }
        })
        .collect()
}

fn unique<'a>(what: &str, names: impl Iterator<Item = &'a str>) -> Result<(), VerifyError> {
    let mut seen = alloc::collections::BTreeSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(err(
                Rule::DuplicateName,
                None,
                None,
                format!("{what} `{n}`"),
            ));
        }
    }
    Ok(())
}

fn func_of<'m>(m: &'m Module, f: u32, what: &str) -> Result<&'m Func, VerifyError> {
    m.funcs.get(f as usize).ok_or_else(|| {
        err(
            Rule::Index,
            None,
            None,
            format!("{what} refers to function {f} of {}", m.funcs.len()),
        )
    })
}

fn check_tables(m: &Module) -> Result<(), VerifyError> {
    // The parameter names are the compiler's business; the VM relies on
    // the name, the source and the types.
    let want = EventDef::fault();
    let types = |e: &EventDef| e.outputs.iter().map(|o| o.1).collect::<Vec<_>>();
    let fault_ok = m.events.get(FAULT_EVENT as usize).is_some_and(|e| {
        e.name == want.name && e.source == want.source && types(e) == types(&want)
    });
    if !fault_ok {
        return Err(err(Rule::FaultEvent, None, None, ""));
    }
    unique("event", m.events.iter().map(|e| e.name.as_str()))?;
    unique("behaviour", m.behaviours.iter().map(|b| b.name.as_str()))?;
    unique("extern", m.externs.iter().map(|x| x.name.as_str()))?;
    unique("sensor", m.sensors.iter().map(|s| s.name.as_str()))?;
    unique("resource", m.resources.iter().map(String::as_str))?;
    unique("global", m.globals.iter().map(|g| g.name.as_str()))?;
    for t in m
        .sensors
        .iter()
        .map(|s| s.ty)
        .chain(m.globals.iter().map(|g| g.ty))
    {
        if t == Type::Unit {
            return Err(err(
                Rule::Signature,
                None,
                None,
                "a sensor or global of type ()",
            ));
        }
    }
    check_type_table(m)?;
    for g in &m.globals {
        if !g.init.value(&m.types).fits_in(g.ty, &m.types) {
            return Err(err(
                Rule::GlobalInit,
                None,
                None,
                format!("global `{}`", g.name),
            ));
        }
    }
    for (ei, e) in m.events.iter().enumerate() {
        if e.outputs.len() > 255 || e.outputs.iter().any(|o| o.1 == Type::Unit) {
            return Err(err(
                Rule::Signature,
                None,
                None,
                format!("event `{}` outputs", e.name),
            ));
        }
        match &e.source {
            EventSource::Detector { func, inputs } => {
                let f = func_of(m, *func, "a detector")?;
                if f.kind != FuncKind::Detector || !f.params.is_empty() {
                    return Err(err(
                        Rule::Signature,
                        Some(*func),
                        None,
                        format!("detector of `{}`", e.name),
                    ));
                }
                if let Some(s) = inputs.iter().find(|&&s| s as usize >= m.sensors.len()) {
                    return Err(err(
                        Rule::Index,
                        None,
                        None,
                        format!("event {ei} input sensor {s}"),
                    ));
                }
            }
            EventSource::Every { period_us } if *period_us <= 0 => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every {period_us} µs", e.name),
                ))
            }
            EventSource::EveryFrom { period_us, .. } if *period_us <= 0 => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every {period_us} µs", e.name),
                ))
            }
            EventSource::EveryFrom { from_us, .. } if !(0..86_400_000_000).contains(from_us) => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` every … from {from_us} µs", e.name),
                ))
            }
            EventSource::At { time_us } if !(0..86_400_000_000).contains(time_us) => {
                return Err(err(
                    Rule::Timer,
                    None,
                    None,
                    format!("`{}` at {time_us} µs", e.name),
                ))
            }
            _ => {}
        }
    }
    for b in &m.behaviours {
        let params: Vec<Type> = b.params.iter().map(|p| p.1).collect();
        let body = func_of(m, b.body, "a behaviour")?;
        if body.kind != FuncKind::Behaviour || body.params != params {
            return Err(err(
                Rule::Signature,
                Some(b.body),
                None,
                format!("body of `${}`", b.name),
            ));
        }
        for h in [b.hooks.on_suspend, b.hooks.on_resume, b.hooks.on_quit]
            .into_iter()
            .flatten()
        {
            let f = func_of(m, h, "a hook")?;
            if f.kind != FuncKind::Hook || f.params != params {
                return Err(err(
                    Rule::Signature,
                    Some(h),
                    None,
                    format!("hook of `${}`", b.name),
                ));
            }
        }
        let mut seen = Vec::new();
        for &r in &b.uses {
            if r as usize >= m.resources.len() || seen.contains(&r) {
                return Err(err(
                    Rule::Index,
                    None,
                    None,
                    format!("`${}` uses resource {r}", b.name),
                ));
            }
            seen.push(r);
        }
    }
    for (ri, r) in m.rules.iter().enumerate() {
        if r.handlers.is_empty() || r.handlers[0].parent.is_some() {
            return Err(err(
                Rule::HandlerTree,
                None,
                None,
                format!("rule {ri} must start with its top handler"),
            ));
        }
        if let Some(p) = r.preempts.iter().find(|&&p| p as usize >= m.rules.len()) {
            return Err(err(
                Rule::Index,
                None,
                None,
                format!("rule {ri} preempts rule {p}"),
            ));
        }
        for (hi, h) in r.handlers.iter().enumerate() {
            if hi > 0 && h.parent.is_none_or(|p| p as usize >= hi) {
                return Err(err(
                    Rule::HandlerTree,
                    None,
                    None,
                    format!("rule {ri} handler {hi}: its parent must come before it"),
                ));
            }
            let ev = m.events.get(h.event as usize).ok_or_else(|| {
                err(
                    Rule::Index,
                    None,
                    None,
                    format!("rule {ri} handler {hi} event {}", h.event),
                )
            })?;
            let f = func_of(m, h.func, "a handler")?;
            let prefix: Vec<Type> = ev
                .outputs
                .iter()
                .take(f.params.len())
                .map(|o| o.1)
                .collect();
            if f.kind != FuncKind::Handler
                || f.ret != Type::Bool
                || f.params.len() > ev.outputs.len()
                || f.params != prefix
            {
                return Err(err(
                    Rule::Signature,
                    Some(h.func),
                    None,
                    format!("rule {ri} handler {hi}"),
                ));
            }
        }
    }
    Ok(())
}

/// What a register holds, as far as the verifier knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum K {
    Int,
    Float,
    Str,
    /// A record or list of this type-table entry.
    Agg(u16),
    /// A bounded loop's trip counter: written only by `LoopInit`, read only
    /// by `LoopBack`, so that nothing else can make a loop run longer.
    Counter,
    /// Not written on every path, or different kinds on different paths.
    Bad,
}

/// The verifier's kind for a kind the instruction table names.
fn reg_kind(k: RegKind) -> K {
    match k {
        RegKind::Int => K::Int,
        RegKind::Float => K::Float,
        RegKind::Str => K::Str,
        RegKind::Counter => K::Counter,
    }
}

fn kind(t: Type) -> K {
    match t {
        Type::Int | Type::Bool | Type::Duration | Type::Enum(_) => K::Int,
        Type::Float => K::Float,
        Type::String => K::Str,
        Type::Record(i) | Type::List(i) => K::Agg(i),
        Type::Unit => K::Bad,
    }
}

/// Whether `t` names an entry of the type table of the right sort.
fn type_ok(types: &[TypeDef], t: Type) -> bool {
    matches!(
        (t, t.def().map(|i| types.get(i as usize))),
        (_, None)
            | (Type::Record(_), Some(Some(TypeDef::Record { .. })))
            | (Type::List(_), Some(Some(TypeDef::List { .. })))
            | (Type::Enum(_), Some(Some(TypeDef::Enum { .. })))
    )
}

/// The type table: each entry refers only to entries before it (so no type
/// contains itself), records have 1..=255 fields and lists a capacity of at
/// least one, nothing holds `()`.
fn check_type_table(m: &Module) -> Result<(), VerifyError> {
    for (i, d) in m.types.iter().enumerate() {
        let earlier = &m.types[..i];
        let ok_ty = |t: &Type| t != &Type::Unit && type_ok(earlier, *t);
        let ok = match d {
            TypeDef::Record { fields, .. } => {
                !fields.is_empty()
                    && fields.len() <= rpl_bytecode::MAX_FIELDS
                    && fields.iter().all(|(_, t)| ok_ty(t))
            }
            TypeDef::List { elem, cap } => *cap >= 1 && ok_ty(elem),
            TypeDef::Enum { variants, .. } => {
                !variants.is_empty() && variants.len() <= u16::MAX as usize
            }
        };
        if !ok {
            return Err(err(Rule::Signature, None, None, format!("type {i}")));
        }
    }
    // Nesting bounds the stack that walking a value takes.
    let depths = rpl_bytecode::limits::type_depths(&m.types)
        .map_err(|i| err(Rule::Signature, None, None, format!("type {i}")))?;
    if let Some(i) = depths
        .iter()
        .position(|&d| d > rpl_bytecode::limits::MAX_TYPE_DEPTH)
    {
        return Err(err(
            Rule::Signature,
            None,
            None,
            format!(
                "type {i} nests {} deep, over the limit of {}",
                depths[i],
                rpl_bytecode::limits::MAX_TYPE_DEPTH
            ),
        ));
    }
    let mut all = Vec::new();
    for f in &m.funcs {
        all.extend(f.params.iter().copied());
        all.push(f.ret);
    }
    for x in &m.externs {
        all.extend(x.params.iter().copied());
        all.push(x.ret);
    }
    for n in &m.natives {
        all.extend(n.params.iter().copied());
        all.push(n.ret);
    }
    all.extend(m.sensors.iter().map(|s| s.ty));
    all.extend(m.globals.iter().map(|g| g.ty));
    for e in &m.events {
        all.extend(e.outputs.iter().map(|o| o.1));
    }
    for b in &m.behaviours {
        all.extend(b.params.iter().map(|p| p.1));
    }
    if let Some(t) = all.iter().find(|t| !type_ok(&m.types, **t)) {
        return Err(err(
            Rule::Index,
            None,
            None,
            format!("{t:?} is not in the type table"),
        ));
    }
    for (i, c) in m.consts.iter().enumerate() {
        if let Const::Agg(t, _) = c {
            let fits = m
                .types
                .get(*t as usize)
                .is_some_and(|d| c.value(&m.types).fits_in(d.as_type(*t), &m.types));
            if !fits {
                return Err(err(
                    Rule::Signature,
                    None,
                    None,
                    format!("constant {i} does not fit type {t}"),
                ));
            }
        }
    }
    Ok(())
}

/// Checks one function; returns the instructions its type check walked.
fn check_func(m: &Module, fi: u32, f: &Func) -> Result<u64, VerifyError> {
    let regs = f.regs as usize;
    if regs > 256 || regs < f.params.len() || regs == 0 {
        return Err(err(
            Rule::FrameSize,
            Some(fi),
            None,
            format!("{} registers for {} parameters", regs, f.params.len()),
        ));
    }
    if f.code.is_empty() || !f.code[f.code.len() - 1].is_terminator() {
        return Err(err(Rule::FallsOffEnd, Some(fi), None, ""));
    }
    if f.code.len().saturating_mul(regs) > MAX_VERIFY_CELLS {
        return Err(err(
            Rule::TooLarge,
            Some(fi),
            None,
            format!("{} instructions × {regs} registers", f.code.len()),
        ));
    }
    // Ranges and placement, on every instruction, reachable or not.
    for (pc, ins) in f.code.iter().enumerate() {
        let at = |rule, detail: String| err(rule, Some(fi), Some(pc as u32), detail);
        for (name, op) in ins.operands() {
            let (ok, table) = match op {
                Operand::Reg(r) => ((r as usize) < regs, "register"),
                Operand::Const(k) => ((k as usize) < m.consts.len(), "constant"),
                Operand::Func(x) => ((x as usize) < m.funcs.len(), "function"),
                Operand::Native(x) => ((x as usize) < m.natives.len(), "native"),
                Operand::Extern(x) => ((x as usize) < m.externs.len(), "extern"),
                Operand::Event(x) => ((x as usize) < m.events.len(), "event"),
                Operand::Behaviour(x) => ((x as usize) < m.behaviours.len(), "behaviour"),
                Operand::Global(x) => ((x as usize) < m.globals.len(), "global"),
                Operand::Sensor(x) => ((x as usize) < m.sensors.len(), "sensor"),
                Operand::Site(x) => ((x as u32) < m.sites, "site"),
                Operand::Type(x) => ((x as usize) < m.types.len(), "type"),
                Operand::Jump(_)
                | Operand::ShortJump(_)
                | Operand::Imm8(_)
                | Operand::Imm16(_)
                | Operand::Count(_)
                | Operand::Trips(_) => (true, ""),
            };
            if !ok {
                let rule = if table == "register" {
                    Rule::Register
                } else {
                    Rule::Index
                };
                return Err(at(rule, format!("{} operand `{name}` = {op}", ins.name())));
            }
        }
        if let Some(off) = ins.jump_offset() {
            let target = pc as i64 + 1 + off as i64;
            if target < 0 || target >= f.code.len() as i64 {
                return Err(at(Rule::Jump, format!("to {target}")));
            }
        }
        // A `Switch`'s entries are `Jmp`s, checked as every jump is.
        if let Some(Err(e)) = flow::table(&f.code, pc) {
            return Err(at(
                Rule::Jump,
                format!("the Switch's entry at {e} is not a Jmp in the code"),
            ));
        }
        // Argument windows must fit the frame.
        let window = |base: u8, n: usize| base as usize + n.max(1) <= regs;
        let fits = match *ins {
            Instr::Call { f: c, base } => window(base.0, m.funcs[c.0 as usize].params.len()),
            Instr::CallNative { n, base } => window(base.0, m.natives[n.0 as usize].params.len()),
            Instr::CallExtern { x, base } | Instr::CallAsync { x, base } => {
                window(base.0, m.externs[x.0 as usize].params.len())
            }
            // The deadline after the arguments.
            Instr::CallAsyncWithin { x, base } => {
                window(base.0, m.externs[x.0 as usize].params.len().max(1) + 1)
            }
            Instr::Log { base, count } => window(base.0, count.0 as usize),
            Instr::Emit { e, base } | Instr::Fire { e, base } => {
                window(base.0, m.events[e.0 as usize].outputs.len())
            }
            Instr::Join { b, base } | Instr::Restart { b, base } => {
                window(base.0, m.behaviours[b.0 as usize].params.len())
            }
            _ => true,
        };
        if !fits {
            return Err(at(
                Rule::FrameSize,
                format!("{}: arguments run past the frame", ins.name()),
            ));
        }
        // Where the table lets it appear, then what the module's tables
        // add: a detector fires only its own event, and a sync call is
        // not of an async extern or a variadic native.
        let placed = match ins.place() {
            Place::Any => true,
            Place::Behaviour => f.kind == FuncKind::Behaviour,
            Place::Handler => f.kind == FuncKind::Handler,
            Place::Detector => f.kind == FuncKind::Detector,
            Place::Emitter => !matches!(f.kind, FuncKind::Detector | FuncKind::Plain { .. }),
        };
        let allowed = placed
            && match *ins {
                Instr::Fire { e, .. } => matches!(
                    &m.events[e.0 as usize].source,
                    EventSource::Detector { func, .. } if *func == fi
                ),
                Instr::CallExtern { x, .. } => !m.externs[x.0 as usize].is_async,
                Instr::CallNative { n, .. } => !m.natives[n.0 as usize].variadic,
                _ => true,
            };
        if !allowed {
            return Err(at(
                Rule::Placement,
                format!("{} in a {:?} function", ins.name(), f.kind),
            ));
        }
    }
    check_types(m, fi, f)
}

/// Dataflow over the control-flow graph: every register read holds the
/// kind the instruction needs, on every path.
/// What a frame's registers hold, as three one-hot bitsets (a register is
/// `Int`, `Float` or `Str` if its bit is set in that set, `Bad` if in none).
/// Meeting two paths is a bitwise AND, so a merge costs 12 words, not one
/// comparison per register.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Kinds {
    int: [u64; 4],
    float: [u64; 4],
    str: [u64; 4],
    agg: [u64; 4],
    counter: [u64; 4],
    /// For registers in `agg`: the type-table entry.
    agg_ty: [u16; 256],
}

impl Kinds {
    const BAD: Kinds = Kinds {
        int: [0; 4],
        float: [0; 4],
        str: [0; 4],
        agg: [0; 4],
        counter: [0; 4],
        agg_ty: [0; 256],
    };

    fn get(&self, r: u8) -> K {
        let (w, b) = ((r / 64) as usize, 1u64 << (r % 64));
        if self.int[w] & b != 0 {
            K::Int
        } else if self.float[w] & b != 0 {
            K::Float
        } else if self.str[w] & b != 0 {
            K::Str
        } else if self.agg[w] & b != 0 {
            K::Agg(self.agg_ty[r as usize])
        } else if self.counter[w] & b != 0 {
            K::Counter
        } else {
            K::Bad
        }
    }

    fn set(&mut self, r: u8, k: K) {
        let (w, b) = ((r / 64) as usize, 1u64 << (r % 64));
        self.int[w] &= !b;
        self.float[w] &= !b;
        self.str[w] &= !b;
        self.agg[w] &= !b;
        self.counter[w] &= !b;
        match k {
            K::Int => self.int[w] |= b,
            K::Float => self.float[w] |= b,
            K::Str => self.str[w] |= b,
            K::Agg(t) => {
                self.agg[w] |= b;
                self.agg_ty[r as usize] = t;
            }
            K::Counter => self.counter[w] |= b,
            K::Bad => {}
        }
    }

    /// Every register from `base` up becomes `Bad`.
    fn clobber_from(&mut self, base: u8) {
        for w in 0..4 {
            let lo = w as u32 * 64;
            let keep = match u32::from(base).checked_sub(lo) {
                None => 0,
                Some(n) if n >= 64 => u64::MAX,
                Some(n) => (1u64 << n) - 1,
            };
            self.int[w] &= keep;
            self.float[w] &= keep;
            self.str[w] &= keep;
            self.agg[w] &= keep;
            self.counter[w] &= keep;
        }
    }

    /// Meets `other` into `self`; whether anything changed.
    fn meet(&mut self, other: &Kinds) -> bool {
        let old = *self;
        for w in 0..4 {
            self.int[w] &= other.int[w];
            self.float[w] &= other.float[w];
            self.str[w] &= other.str[w];
            self.counter[w] &= other.counter[w];
            // An aggregate on both paths, of different types, is neither.
            let mut both = self.agg[w] & other.agg[w];
            let mut bits = both;
            while bits != 0 {
                let r = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if self.agg_ty[r] != other.agg_ty[r] {
                    both &= !(1u64 << (r % 64));
                }
            }
            self.agg[w] = both;
        }
        *self != old
    }
}

/// The operand-type dataflow (rule `OperandType`) over the function's basic
/// blocks, taken in reverse postorder so that straight-line code and
/// diamonds are walked once; only a loop's blocks are walked again, when
/// its back edge changes what their entry holds. Returns the instructions
/// walked.
fn check_types(m: &Module, fi: u32, f: &Func) -> Result<u64, VerifyError> {
    use alloc::collections::BinaryHeap;
    use core::cmp::Reverse;
    let code = &f.code[..];
    let n = code.len();
    // Blocks start at 0, at every jump target, and after every jump or
    // terminator (the ranges, targets and tables were checked before).
    let mut leader = vec![false; n];
    leader[0] = true;
    for (pc, ins) in code.iter().enumerate() {
        for t in flow::jump_targets(code, pc) {
            leader[t as usize] = true;
        }
        if flow::ends_block(ins) && pc + 1 < n {
            leader[pc + 1] = true;
        }
    }
    let starts: Vec<usize> = (0..n).filter(|&pc| leader[pc]).collect();
    drop(leader);
    let block_at = |pc: usize| starts.partition_point(|&s| s <= pc) - 1;
    let end_of = |b: usize| starts.get(b + 1).copied().unwrap_or(n);
    let succs = |b: usize| {
        let last = end_of(b) - 1;
        let ins = code[last];
        let fall = (!ins.is_terminator() && last + 1 < n).then_some(b + 1);
        let jumps = flow::jump_targets(code, last).map(|t| block_at(t as usize));
        fall.into_iter().chain(jumps)
    };
    // Reverse postorder by an iterative depth-first walk.
    let nb = starts.len();
    let mut order = vec![u32::MAX; nb];
    let mut post = Vec::with_capacity(nb);
    let mut seen = vec![false; nb];
    let mut stack: Vec<(usize, bool)> = vec![(0, false)];
    while let Some((b, done)) = stack.pop() {
        if done {
            post.push(b);
            continue;
        }
        if seen[b] {
            continue;
        }
        seen[b] = true;
        stack.push((b, true));
        for t in succs(b) {
            if !seen[t] {
                stack.push((t, false));
            }
        }
    }
    for (i, &b) in post.iter().rev().enumerate() {
        order[b] = i as u32;
    }
    let by_order: Vec<usize> = post.iter().rev().copied().collect();

    let mut entry = Kinds::BAD;
    for (i, t) in f.params.iter().enumerate() {
        entry.set(i as u8, kind(*t));
    }
    let mut states: Vec<Option<Kinds>> = vec![None; nb];
    states[0] = Some(entry);
    let mut queued = vec![false; nb];
    let mut work = BinaryHeap::from([Reverse(0u32)]);
    queued[0] = true;
    let mut steps = 0u64;
    while let Some(Reverse(o)) = work.pop() {
        let b = by_order[o as usize];
        queued[b] = false;
        let Some(mut s) = states[b] else {
            continue;
        };
        for pc in starts[b]..end_of(b) {
            steps += 1;
            transfer(m, fi, f, pc, &mut s)?;
        }
        for t in succs(b) {
            let changed = match &mut states[t] {
                slot @ None => {
                    *slot = Some(s);
                    true
                }
                Some(old) => old.meet(&s),
            };
            if changed && !queued[t] {
                queued[t] = true;
                work.push(Reverse(order[t]));
            }
        }
    }
    Ok(steps)
}

/// What instruction `pc` needs of the registers and does to them.
fn transfer(m: &Module, fi: u32, f: &Func, pc: usize, s: &mut Kinds) -> Result<(), VerifyError> {
    let ins = f.code[pc];
    let at = |detail: String| err(Rule::OperandType, Some(fi), Some(pc as u32), detail);
    let need = |s: &Kinds, r: u8, k: K| -> Result<(), VerifyError> {
        if s.get(r) == k && k != K::Bad {
            Ok(())
        } else {
            Err(at(format!(
                "{} reads r{r} as {k:?} but it holds {:?}",
                ins.name(),
                s.get(r)
            )))
        }
    };
    let need_window = |s: &Kinds, base: u8, types: &[Type]| -> Result<(), VerifyError> {
        for (i, t) in types.iter().enumerate() {
            need(s, base + i as u8, kind(*t))?;
        }
        Ok(())
    };
    // The field type of the record in `r`, and the element type of the
    // list in `r`.
    let field = |s: &Kinds, r: u8, i: u8| -> Result<Type, VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize) {
                Some(TypeDef::Record { fields, .. }) if (i as usize) < fields.len() => {
                    Ok(fields[i as usize].1)
                }
                _ => Err(at(format!(
                    "{} reads field {i} of r{r}, a t{t}",
                    ins.name()
                ))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a record but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    let elem = |s: &Kinds, r: u8| -> Result<Type, VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize) {
                Some(TypeDef::List { elem, .. }) => Ok(*elem),
                _ => Err(at(format!("{} reads r{r}, a t{t}, as a list", ins.name()))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a list but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    // Most instructions read and write fixed kinds, as the table says.
    if let Some(sig) = ins.signature() {
        for &(r, k) in &sig.reads[..sig.n as usize] {
            need(s, r, reg_kind(k))?;
        }
        if let Some((r, k)) = sig.write {
            s.set(r, reg_kind(k));
        }
        return Ok(());
    }
    // The rest: their kinds come from the module's tables.
    use Instr::*;
    match ins {
        Move { dst, src } => {
            if s.get(src.0) == K::Bad {
                return Err(at(format!("Move reads r{} before it is written", src.0)));
            }
            // A trip counter cannot be copied: a copy written back would
            // reset it.
            let k = match s.get(src.0) {
                K::Counter => K::Bad,
                k => k,
            };
            s.set(dst.0, k);
        }
        LoadK { dst, k } => {
            let k = match m.consts[k.0 as usize] {
                Const::Int(_) => K::Int,
                Const::Float(_) => K::Float,
                Const::Str(_) => K::Str,
                Const::Agg(t, _) => K::Agg(t),
            };
            s.set(dst.0, k);
        }
        GetGlobal { dst, g } => s.set(dst.0, kind(m.globals[g.0 as usize].ty)),
        SetGlobal { src, g } => need(s, src.0, kind(m.globals[g.0 as usize].ty))?,
        GetSensor { dst, s: x } => s.set(dst.0, kind(m.sensors[x.0 as usize].ty)),
        MakeRecord { dst, t } => {
            let Some(TypeDef::Record { fields, .. }) = m.types.get(t.0 as usize) else {
                return Err(at(format!("MakeRecord of t{}, not a record", t.0)));
            };
            if dst.0 as usize + fields.len() > f.regs as usize {
                return Err(err(
                    Rule::FrameSize,
                    Some(fi),
                    Some(pc as u32),
                    "MakeRecord: fields run past the frame",
                ));
            }
            let types: Vec<Type> = fields.iter().map(|x| x.1).collect();
            need_window(s, dst.0, &types)?;
            s.set(dst.0, K::Agg(t.0));
        }
        MakeList { dst, t } => {
            if !matches!(m.types.get(t.0 as usize), Some(TypeDef::List { .. })) {
                return Err(at(format!("MakeList of t{}, not a list", t.0)));
            }
            s.set(dst.0, K::Agg(t.0));
        }
        GetField { dst, a, i } => {
            let t = field(s, a.0, i.0)?;
            s.set(dst.0, kind(t));
        }
        SetField { a, i, src } => {
            let t = field(s, a.0, i.0)?;
            need(s, src.0, kind(t))?;
        }
        Index { dst, a, i } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            s.set(dst.0, kind(t));
        }
        Pop { dst, a } => {
            let t = elem(s, a.0)?;
            s.set(dst.0, kind(t));
        }
        SetIndex { a, i, src } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            need(s, src.0, kind(t))?;
        }
        Push { a, src } => {
            let t = elem(s, a.0)?;
            need(s, src.0, kind(t))?;
        }
        PushG { g, src } | PopG { dst: src, g } => {
            let gty = m.globals[g.0 as usize].ty;
            let t = match gty.def().and_then(|i| m.types.get(i as usize)) {
                Some(TypeDef::List { elem, .. }) if matches!(gty, Type::List(_)) => *elem,
                _ => {
                    return Err(at(format!(
                        "{} works on global {}, which is not a list",
                        ins.name(),
                        g.0
                    )))
                }
            };
            if matches!(ins, PushG { .. }) {
                need(s, src.0, kind(t))?;
            } else {
                s.set(src.0, kind(t));
            }
        }
        Len { dst, a } => {
            elem(s, a.0)?;
            s.set(dst.0, K::Int);
        }
        EqA { dst, a, b } | NeA { dst, a, b } => {
            match (s.get(a.0), s.get(b.0)) {
                (K::Agg(x), K::Agg(y)) if x == y => {}
                (x, y) => return Err(at(format!("{} compares {x:?} with {y:?}", ins.name()))),
            }
            s.set(dst.0, K::Int);
        }
        ToStr { dst, t } => {
            let Some(d) = m.types.get(t.0 as usize) else {
                return Err(at(format!("ToStr of t{}", t.0)));
            };
            need(s, dst.0, kind(d.as_type(t.0)))?;
            s.set(dst.0, K::Str);
        }
        Ret { src } => {
            if f.ret == Type::Unit {
                return Err(at(
                    "Ret with a value in a function that returns nothing".into()
                ));
            }
            need(s, src.0, kind(f.ret))?;
        }
        Call { f: c, base } => {
            let callee = &m.funcs[c.0 as usize];
            if !matches!(callee.kind, FuncKind::Plain { .. }) {
                return Err(err(
                    Rule::Placement,
                    Some(fi),
                    Some(pc as u32),
                    "Call of a function that is not a plain function",
                ));
            }
            need_window(s, base.0, &callee.params)?;
            // The callee's frame overwrites everything from `base` up.
            s.clobber_from(base.0);
            if callee.ret != Type::Unit {
                s.set(base.0, kind(callee.ret));
            }
        }
        CallNative { n, base } => {
            let imp = &m.natives[n.0 as usize];
            need_window(s, base.0, &imp.params)?;
            if imp.ret != Type::Unit {
                s.set(base.0, kind(imp.ret));
            }
        }
        CallAsyncWithin { x, base } => {
            let def = &m.externs[x.0 as usize];
            if !def.is_async {
                return Err(err(
                    Rule::Placement,
                    Some(fi),
                    Some(pc as u32),
                    "CallAsyncWithin of a sync extern",
                ));
            }
            need_window(s, base.0, &def.params)?;
            let flag = base.0 + def.params.len().max(1) as u8;
            need(s, flag, K::Int)?;
            if def.ret != Type::Unit {
                s.set(base.0, kind(def.ret));
            }
            s.set(flag, K::Int);
        }
        CallExtern { x, base } | CallAsync { x, base } => {
            let def = &m.externs[x.0 as usize];
            need_window(s, base.0, &def.params)?;
            if def.ret != Type::Unit {
                s.set(base.0, kind(def.ret));
            }
        }
        Log { base, count } => {
            for i in 0..count.0 {
                need(s, base.0 + i, K::Str)?;
            }
        }
        Emit { e, base } | Fire { e, base } => {
            let types: Vec<Type> = m.events[e.0 as usize].outputs.iter().map(|o| o.1).collect();
            need_window(s, base.0, &types)?;
        }
        Join { b, base } | Restart { b, base } => {
            let types: Vec<Type> = m.behaviours[b.0 as usize]
                .params
                .iter()
                .map(|p| p.1)
                .collect();
            need_window(s, base.0, &types)?;
        }
        // A fixed signature returned above; an instruction without one
        // and without a rule here would be a table the verifier does not
        // know: refuse it rather than let it pass unchecked.
        _ => return Err(at(format!("{} has no type rule", ins.name()))),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{transfer, Kinds, K};
    #[allow(unused_imports)]
    use crate::prelude::*;
    use rpl_bytecode::instr::{Instr, SigInfo, OPS};
    use rpl_bytecode::module::*;
    use rpl_bytecode::Type;

    /// Every row the table marks `custom` has a rule in `transfer`: with
    /// one entry in each table, its all-zero form may be refused for its
    /// operands' kinds, but never for want of a rule.
    #[test]
    fn every_custom_row_has_a_type_rule() {
        let func = Func {
            name: "f".into(),
            kind: FuncKind::Behaviour,
            params: vec![],
            ret: Type::Int,
            regs: 8,
            bound: 0,
            code: vec![],
            lines: vec![],
        };
        let m = Module {
            types: vec![rpl_bytecode::TypeDef::Record {
                name: "P".into(),
                fields: vec![("x".into(), Type::Int)],
            }],
            consts: vec![Const::Int(1)],
            funcs: vec![func.clone()],
            natives: vec![NativeImport {
                name: "n".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                variadic: false,
            }],
            externs: vec![ExternDef {
                name: "x".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                is_async: true,
            }],
            sensors: vec![SensorDef {
                name: "s".into(),
                ty: Type::Int,
            }],
            globals: vec![GlobalDef {
                name: "g".into(),
                ty: Type::Int,
                init: Const::Int(0),
            }],
            events: vec![EventDef {
                name: "E".into(),
                outputs: vec![("v".into(), Type::Int)],
                source: EventSource::None,
            }],
            behaviours: vec![BehaviourDef {
                name: "B".into(),
                params: vec![("v".into(), Type::Int)],
                uses: vec![],
                body: 0,
                hooks: Hooks::default(),
            }],
            ..Module::default()
        };
        let mut custom = 0;
        for op in OPS.iter().filter(|op| op.sig == SigInfo::Custom) {
            custom += 1;
            let ins = Instr::decode(op.code as u32).expect("the all-zero form decodes");
            let mut f = func.clone();
            f.code = vec![ins];
            let mut s = Kinds::BAD;
            for r in 0..8 {
                s.set(r, K::Int);
            }
            if let Err(e) = transfer(&m, 0, &f, 0, &mut s) {
                assert!(!e.detail.contains("no type rule"), "{}: {e}", op.name);
            }
        }
        assert!(custom > 20, "{custom} custom rows");
    }

    #[test]
    fn kinds_set_get_meet_and_clobber() {
        let mut a = Kinds::BAD;
        for r in 0..=255u8 {
            a.set(r, [K::Int, K::Float, K::Str][r as usize % 3]);
        }
        for r in 0..=255u8 {
            assert_eq!(a.get(r), [K::Int, K::Float, K::Str][r as usize % 3]);
        }
        let mut b = a;
        b.set(64, K::Str);
        assert!(!b.clone().meet(&b), "meeting itself changes nothing");
        assert!(b.meet(&a), "r64 differs");
        assert_eq!(b.get(64), K::Bad);
        assert_eq!(b.get(63), a.get(63));
        for base in [0u8, 1, 63, 64, 65, 128, 255] {
            let mut c = a;
            c.clobber_from(base);
            for r in 0..=255u8 {
                let want = if r >= base { K::Bad } else { a.get(r) };
                assert_eq!(c.get(r), want, "base {base} r{r}");
            }
        }
    }
}
