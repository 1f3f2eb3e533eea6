//! The verifier. Every module passes it before it runs, whether it came
//! from a file or from the compiler. A [`Verified`] module can never make
//! the VM panic, index out of bounds, or run a bounded body for more than
//! its declared bound; `spec/bytecode.md` lists the rules, and each has a
//! test on a hand-broken module.

use rpl_bytecode::bound::{compute_all, BoundError};
use rpl_bytecode::instr::{Instr, Operand};
use rpl_bytecode::module::*;
use rpl_bytecode::{Type, Value};
use std::fmt;
use std::sync::Arc;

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
    pub rule: Rule,
    /// The function and instruction, when the problem is in code.
    pub func: Option<u32>,
    pub pc: Option<u32>,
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

impl std::error::Error for VerifyError {}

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
}

impl Verified {
    pub fn module(&self) -> &Module {
        &self.inner.module
    }

    /// Constant `k` as a value. Verified code only asks for constants that
    /// exist.
    pub fn constant(&self, k: u16) -> &Value {
        &self.inner.consts[k as usize]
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
    let m = &module;
    check_tables(m)?;
    let natives = resolve_natives(m)?;
    for (i, f) in m.funcs.iter().enumerate() {
        check_func(m, i as u32, f)?;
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
    let consts = m
        .consts
        .iter()
        .map(|c| match c {
            Const::Int(i) => Value::Int(*i),
            Const::Float(x) => Value::Float(*x),
            Const::Str(s) => Value::Str(rpl_bytecode::Str::unmetered(s.as_str())),
        })
        .collect();
    Ok(Verified {
        inner: Arc::new(VerifiedInner {
            module,
            consts,
            natives,
        }),
    })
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
    let mut seen = std::collections::BTreeSet::new();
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
    let fault_ok = m.events.first().is_some_and(|e| {
        e.name == "Fault"
            && e.source == EventSource::None
            && e.outputs.iter().map(|o| o.1).collect::<Vec<_>>() == [Type::String, Type::String]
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
    for g in &m.globals {
        let v = match &g.init {
            Const::Int(i) => Value::Int(*i),
            Const::Float(x) => Value::Float(*x),
            Const::Str(_) => Value::from(""),
        };
        if !v.fits(g.ty) {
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
    /// Not written on every path, or different kinds on different paths.
    Bad,
}

fn kind(t: Type) -> K {
    match t {
        Type::Int | Type::Bool | Type::Duration => K::Int,
        Type::Float => K::Float,
        Type::String => K::Str,
        Type::Unit => K::Bad,
    }
}

fn check_func(m: &Module, fi: u32, f: &Func) -> Result<(), VerifyError> {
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
                Operand::Jump(_) | Operand::Imm8(_) | Operand::Imm16(_) | Operand::Count(_) => {
                    (true, "")
                }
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
        // Argument windows must fit the frame.
        let window = |base: u8, n: usize| base as usize + n.max(1) <= regs;
        let fits = match *ins {
            Instr::Call { f: c, base } => window(base.0, m.funcs[c.0 as usize].params.len()),
            Instr::CallNative { n, base } => window(base.0, m.natives[n.0 as usize].params.len()),
            Instr::CallExtern { x, base } | Instr::CallAsync { x, base } => {
                window(base.0, m.externs[x.0 as usize].params.len())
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
        let allowed = match ins {
            Instr::Fire { e, .. } => {
                f.kind == FuncKind::Detector
                    && matches!(&m.events[e.0 as usize].source, EventSource::Detector { func, .. } if *func == fi)
            }
            Instr::Edge { .. } => f.kind == FuncKind::Detector,
            Instr::Join { .. }
            | Instr::Suspend { .. }
            | Instr::Resume { .. }
            | Instr::Quit { .. }
            | Instr::Restart { .. } => f.kind == FuncKind::Handler,
            Instr::Wait { .. } | Instr::WaitTick {} | Instr::CallAsync { .. } => {
                f.kind == FuncKind::Behaviour
            }
            Instr::CallExtern { x, .. } => !m.externs[x.0 as usize].is_async,
            Instr::Emit { .. } => !matches!(f.kind, FuncKind::Detector | FuncKind::Plain { .. }),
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
fn check_types(m: &Module, fi: u32, f: &Func) -> Result<(), VerifyError> {
    let regs = f.regs as usize;
    let n = f.code.len();
    let mut states: Vec<Option<Vec<K>>> = vec![None; n];
    let mut entry = vec![K::Bad; regs];
    for (i, t) in f.params.iter().enumerate() {
        entry[i] = kind(*t);
    }
    states[0] = Some(entry);
    let mut work = vec![0usize];
    while let Some(pc) = work.pop() {
        let Some(mut s) = states[pc].clone() else {
            continue;
        };
        let ins = f.code[pc];
        let at = |detail: String| err(Rule::OperandType, Some(fi), Some(pc as u32), detail);
        let need = |s: &[K], r: u8, k: K| -> Result<(), VerifyError> {
            if s[r as usize] == k && k != K::Bad {
                Ok(())
            } else {
                Err(at(format!(
                    "{} reads r{r} as {k:?} but it holds {:?}",
                    ins.name(),
                    s[r as usize]
                )))
            }
        };
        let need_window = |s: &[K], base: u8, types: &[Type]| -> Result<(), VerifyError> {
            for (i, t) in types.iter().enumerate() {
                need(s, base + i as u8, kind(*t))?;
            }
            Ok(())
        };
        use Instr::*;
        match ins {
            Move { dst, src } => {
                if s[src.0 as usize] == K::Bad {
                    return Err(at(format!("Move reads r{} before it is written", src.0)));
                }
                s[dst.0 as usize] = s[src.0 as usize];
            }
            LoadK { dst, k } => {
                s[dst.0 as usize] = match m.consts[k.0 as usize] {
                    Const::Int(_) => K::Int,
                    Const::Float(_) => K::Float,
                    Const::Str(_) => K::Str,
                }
            }
            LoadI { dst, .. } => s[dst.0 as usize] = K::Int,
            GetGlobal { dst, g } => s[dst.0 as usize] = kind(m.globals[g.0 as usize].ty),
            SetGlobal { src, g } => need(&s, src.0, kind(m.globals[g.0 as usize].ty))?,
            GetSensor { dst, s: x } => s[dst.0 as usize] = kind(m.sensors[x.0 as usize].ty),
            AddI { dst, a, b }
            | SubI { dst, a, b }
            | MulI { dst, a, b }
            | DivI { dst, a, b }
            | RemI { dst, a, b }
            | EqI { dst, a, b }
            | NeI { dst, a, b }
            | LtI { dst, a, b }
            | LeI { dst, a, b } => {
                need(&s, a.0, K::Int)?;
                need(&s, b.0, K::Int)?;
                s[dst.0 as usize] = K::Int;
            }
            NegI { dst, a } | AddImm { dst, a, .. } | Not { dst, a } => {
                need(&s, a.0, K::Int)?;
                s[dst.0 as usize] = K::Int;
            }
            AddF { dst, a, b }
            | SubF { dst, a, b }
            | MulF { dst, a, b }
            | DivF { dst, a, b }
            | RemF { dst, a, b } => {
                need(&s, a.0, K::Float)?;
                need(&s, b.0, K::Float)?;
                s[dst.0 as usize] = K::Float;
            }
            EqF { dst, a, b } | NeF { dst, a, b } | LtF { dst, a, b } | LeF { dst, a, b } => {
                need(&s, a.0, K::Float)?;
                need(&s, b.0, K::Float)?;
                s[dst.0 as usize] = K::Int;
            }
            NegF { dst, a } => {
                need(&s, a.0, K::Float)?;
                s[dst.0 as usize] = K::Float;
            }
            MulDF { dst, a, b } | DivDF { dst, a, b } => {
                need(&s, a.0, K::Int)?;
                need(&s, b.0, K::Float)?;
                s[dst.0 as usize] = K::Int;
            }
            DivDD { dst, a, b } => {
                need(&s, a.0, K::Int)?;
                need(&s, b.0, K::Int)?;
                s[dst.0 as usize] = K::Float;
            }
            Concat { dst, a, b } => {
                need(&s, a.0, K::Str)?;
                need(&s, b.0, K::Str)?;
                s[dst.0 as usize] = K::Str;
            }
            EqS { dst, a, b } | NeS { dst, a, b } | LtS { dst, a, b } | LeS { dst, a, b } => {
                need(&s, a.0, K::Str)?;
                need(&s, b.0, K::Str)?;
                s[dst.0 as usize] = K::Int;
            }
            Jmp { .. }
            | RetNone {}
            | WaitTick {}
            | Suspend { .. }
            | Resume { .. }
            | Quit { .. } => {}
            JmpIf { cond, .. } | JmpIfNot { cond, .. } => need(&s, cond.0, K::Int)?,
            JmpLtI { a, b, .. } => {
                need(&s, a.0, K::Int)?;
                need(&s, b.0, K::Int)?;
            }
            ForLoop { i, n, .. } => {
                need(&s, i.0, K::Int)?;
                need(&s, n.0, K::Int)?;
            }
            Ret { src } => {
                if f.ret == Type::Unit {
                    return Err(at(
                        "Ret with a value in a function that returns nothing".into()
                    ));
                }
                need(&s, src.0, kind(f.ret))?;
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
                need_window(&s, base.0, &callee.params)?;
                // The callee's frame overwrites everything from `base` up.
                for k in s.iter_mut().skip(base.0 as usize) {
                    *k = K::Bad;
                }
                if callee.ret != Type::Unit {
                    s[base.0 as usize] = kind(callee.ret);
                }
            }
            CallNative { n, base } => {
                let imp = &m.natives[n.0 as usize];
                need_window(&s, base.0, &imp.params)?;
                if imp.ret != Type::Unit {
                    s[base.0 as usize] = kind(imp.ret);
                }
            }
            CallExtern { x, base } | CallAsync { x, base } => {
                let def = &m.externs[x.0 as usize];
                need_window(&s, base.0, &def.params)?;
                if def.ret != Type::Unit {
                    s[base.0 as usize] = kind(def.ret);
                }
            }
            Log { base, count } => {
                for i in 0..count.0 {
                    need(&s, base.0 + i, K::Str)?;
                }
            }
            Wait { d } => need(&s, d.0, K::Int)?,
            Emit { e, base } | Fire { e, base } => {
                let types: Vec<Type> = m.events[e.0 as usize].outputs.iter().map(|o| o.1).collect();
                need_window(&s, base.0, &types)?;
            }
            Edge { r, .. } => need(&s, r.0, K::Int)?,
            Join { b, base } | Restart { b, base } => {
                let types: Vec<Type> = m.behaviours[b.0 as usize]
                    .params
                    .iter()
                    .map(|p| p.1)
                    .collect();
                need_window(&s, base.0, &types)?;
            }
        }
        let mut succ = Vec::with_capacity(2);
        if !ins.is_terminator() {
            succ.push(pc + 1);
        }
        if let Some(off) = ins.jump_offset() {
            succ.push((pc as i64 + 1 + off as i64) as usize);
        }
        for t in succ {
            match &mut states[t] {
                slot @ None => {
                    *slot = Some(s.clone());
                    work.push(t);
                }
                Some(old) => {
                    let mut changed = false;
                    for (o, k) in old.iter_mut().zip(&s) {
                        if *o != *k && *o != K::Bad {
                            *o = K::Bad;
                            changed = true;
                        }
                    }
                    if changed {
                        work.push(t);
                    }
                }
            }
        }
    }
    Ok(())
}
