//! The interpreter loop.
//!
//! [`run`] executes one thread for at most `fuel` instructions. The hot
//! state (pc, frame base, code) lives in locals and is written back only
//! when the thread leaves the loop or changes frame, as `luaV_execute`
//! does. Handlers are grouped by kind in one `match`.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::fault::{Fault, FaultKind};
use crate::thread::{Frame, Outcome, Thread};
use crate::verify::Verified;
use crate::Limits;
use rpl_bytecode::instr::{Instr, Reg};
use rpl_bytecode::ops;
use rpl_bytecode::value::{self, StrMeter};
use rpl_bytecode::work::TEXT_UNITS;
use rpl_bytecode::REGISTER_BYTES;
use rpl_bytecode::{Type, TypeDef, Value};
use rpl_stdlib::{NativeCx, NativeFn};

/// What a running thread can reach outside itself: the host's sync
/// externs and the log.
pub trait Host {
    /// Calls sync extern `ext` (an index into the module's externs).
    ///
    /// # Errors
    /// A message; the calling thread faults with it.
    fn call_extern(&mut self, ext: u32, args: &[Value]) -> Result<Value, String>;
    /// A `log(...)` line from the program.
    fn log(&mut self, text: String);
}

/// What a behaviour operation names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Who {
    /// `$B`, by behaviour index: the behaviour, or for an instanced one a
    /// new instance (`join`) or every instance (`suspend`, `resume`,
    /// `quit`).
    Behaviour(u32),
    /// `$B[k]`: one instance, by its slot (`Module::slot`).
    Instance(u32),
}

/// For test listings: `3` for behaviour 3, `slot 5` for the instance in
/// slot 5.
impl core::fmt::Display for Who {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Who::Behaviour(b) => write!(f, "{b}"),
            Who::Instance(s) => write!(f, "slot {s}"),
        }
    }
}

/// A behaviour operation a rule asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// `join $B(args)`.
    Join(Who, Vec<Value>),
    /// `suspend $B`.
    Suspend(Who),
    /// `resume $B`.
    Resume(Who),
    /// `quit $B`.
    Quit(Who),
    /// `restart $B(args)`: quit and join anew in one operation.
    Restart(Who, Vec<Value>),
}

/// What a thread did that the scheduler acts on after it stops.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Effects {
    /// `emit E(...)`, in order.
    pub emitted: Vec<(u32, Vec<Value>)>,
    /// The first `fire(...)` of a detector run.
    pub fired: Option<(u32, Vec<Value>)>,
    /// Behaviour operations, in order.
    pub ops: Vec<Op>,
    /// Events queued with `emit` this tick, by every thread (the limit is
    /// per tick, so that no chain of runs can amplify past it).
    pub queued_in_tick: usize,
    /// Bytes logged this tick, by every thread.
    pub logged_in_tick: usize,
}

impl Effects {
    /// Starts a tick's meters again.
    pub fn new_tick(&mut self) {
        self.queued_in_tick = 0;
        self.logged_in_tick = 0;
    }

    /// Forgets what the last run did (the tick's meters stay). Most runs
    /// did none of it (a wake that waits again), so each part is emptied
    /// only if it holds something.
    #[inline]
    pub fn clear(&mut self) {
        if !self.emitted.is_empty() {
            self.emitted.clear();
        }
        if self.fired.is_some() {
            self.fired = None;
        }
        if !self.ops.is_empty() {
            self.ops.clear();
        }
    }
}

/// Virtual time as the program sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clock {
    /// The tick number.
    pub tick: u64,
    /// Microseconds since tick 0.
    pub now_us: i64,
    /// Microseconds since midnight.
    pub clock_us: i64,
    /// The tick period, in microseconds (`period()`; 0 outside a VM's
    /// ticks, for a bare `Instance`).
    pub period_us: i64,
}

/// Everything outside the thread that instructions touch.
pub struct Env<'a> {
    pub program: &'a Verified,
    /// The module's natives, resolved by the linker.
    pub natives: &'a [NativeFn],
    pub globals: &'a mut [Value],
    pub sensors: &'a [Value],
    pub sites: &'a mut [bool],
    pub host: &'a mut dyn Host,
    pub effects: &'a mut Effects,
    pub limits: &'a Limits,
    pub meter: &'a StrMeter,
    /// The most fuel this thread is ever given at once (a behaviour's
    /// slice, the tick's bounded budget): an instruction whose work on an
    /// aggregate passes it can never run, and faults.
    pub most: u64,
    /// A debugger's probe: asked before every instruction (`crate::probe`).
    pub probe: Option<&'a mut (dyn crate::probe::Probe + 'static)>,
    /// Who this run is for, to tell the probe when it starts (`None`: a
    /// run resumed after a pause, or not the scheduler's).
    pub enter: Option<crate::probe::Runner>,
    /// What natives see (the clock, the generator, the running instance),
    /// made once per run rather than per call; `run` sets the instance
    /// from the thread.
    pub cx: NativeCx<'a>,
}

/// The instructions `crate::lists` runs, as one pattern (`run` sends them
/// to `cold`, which hands them on).
macro_rules! list_methods {
    () => {
        Instr::Insert { .. }
            | Instr::Remove { .. }
            | Instr::SwapRemove { .. }
            | Instr::Clear { .. }
            | Instr::Find { .. }
            | Instr::Min { .. }
            | Instr::Max { .. }
            | Instr::Sort { .. }
            | Instr::SortBy { .. }
            | Instr::Slice { .. }
    };
}

/// The instructions `crate::maps` runs, as one pattern.
macro_rules! map_methods {
    () => {
        Instr::MapGet { .. }
            | Instr::MapGetOr { .. }
            | Instr::MapInsert { .. }
            | Instr::MapRemove { .. }
            | Instr::MapHas { .. }
    };
}

/// Why an out-of-line instruction did not complete.
pub(crate) enum Cold {
    /// It faulted.
    Fault(FaultKind),
    /// Its work needs more fuel than is left: it did nothing, and runs
    /// again, first, when the thread next runs.
    Yield,
}

impl From<FaultKind> for Cold {
    fn from(k: FaultKind) -> Cold {
        Cold::Fault(k)
    }
}

/// Runs `thread` until it finishes, blocks, faults or has used `fuel`
/// instructions; `fuel` is decreased by what it used.
pub fn run(env: &mut Env, thread: &mut Thread, fuel: &mut u64) -> Outcome {
    let module = env.program.module();
    // A thread made for another program would index its functions.
    if thread.program != env.program.id() {
        if let Some(f) = thread.frames.last() {
            let at = Fault {
                kind: FaultKind::ForeignThread,
                func: f.func,
                pc: f.pc,
                line: None,
                file: None,
                func_name: String::new(),
            };
            thread.frames.clear();
            return Outcome::Faulted(at);
        }
    }
    // A thread made or reset since it last ran brings its registers under
    // the meter before it runs an instruction.
    if !thread.charge.set(env.meter, thread.live * REGISTER_BYTES) {
        return match thread.frames.last().copied() {
            Some(f) => faulted(
                &mut thread.frames,
                FaultKind::MemoryLimit,
                f.func,
                module,
                f.pc as usize,
            ),
            None => Outcome::Finished(None),
        };
    }
    // A thread runs in one window size, the widest its calls can reach,
    // from that size's copy of the loop.
    let Some(entry) = thread.frames.first() else {
        return Outcome::Finished(None);
    };
    env.cx.instance = thread.instance;
    // A probed run has a loop of its own, so that an unprobed one pays
    // nothing for probes.
    let probed = match env.probe.as_deref_mut() {
        Some(p) => {
            if let Some(who) = env.enter {
                p.enter(who);
            }
            true
        }
        None => false,
    };
    match (window(env.program.reach_regs(entry.func)), probed) {
        (16, false) => frame::<16, false>(env, thread, fuel),
        (64, false) => frame::<64, false>(env, thread, fuel),
        (_, false) => frame::<256, false>(env, thread, fuel),
        (16, true) => frame::<16, true>(env, thread, fuel),
        (64, true) => frame::<64, true>(env, thread, fuel),
        (_, true) => frame::<256, true>(env, thread, fuel),
    }
}

/// The register window of a function with `regs` registers: 16, 64 or 256.
fn window(regs: u16) -> usize {
    match regs {
        0..=16 => 16,
        17..=64 => 64,
        _ => 256,
    }
}

/// Runs the thread with a register window of `N` (see [`window`]): each
/// frame's registers are an array of `N`, so that an index masked by
/// `N - 1` needs no bounds check. Every function the thread can reach has
/// at most `N` registers and the verifier has proved each index below that
/// count, so the mask never changes one. The window past the registers in
/// use is slack: ints, never charged, at most `N - 1` of them.
///
/// `PROBE`: ask `env.probe` before each instruction (and run loop heads
/// through the main dispatch, so that none is missed).
#[inline(never)]
fn frame<const N: usize, const PROBE: bool>(
    env: &mut Env,
    thread: &mut Thread,
    fuel: &mut u64,
) -> Outcome {
    let module = env.program.module();
    let Thread {
        regs,
        frames,
        async_dst,
        async_flag,
        live,
        charge,
        stepped,
        ..
    } = thread;
    // The top frame's window: slack of ints past the registers in use,
    // never charged and never read (the verifier); `Thread::trim` drops it.
    let Some(&top) = frames.last() else {
        return Outcome::Finished(None);
    };
    widen(regs, top.base as usize + N);
    // The frame to run: a copy of the top one, made by the call or return
    // that put it there rather than read back from `frames`.
    let mut cur = top;
    // The call depth limit, read once rather than through `env` per call.
    let depth = env.limits.call_depth as usize;
    'frames: loop {
        let Frame {
            func: fi,
            pc: start,
            base,
        } = cur;
        let func = &module.funcs[fi as usize];
        let code = &func.code[..];
        let base = base as usize;
        let mut pc = start as usize;
        // Fuel in a local, written back whenever the loop is left.
        let mut left = *fuel;
        // The frame's registers as a slice: its pointer and length stay in
        // machine registers, where a `Vec` would be reloaded after every
        // write.
        // The window was made when the frame was pushed (or the thread
        // started running, below).
        let Some(fr) = regs
            .get_mut(base..base + N)
            .and_then(|w| <&mut [Value; N]>::try_from(w).ok())
        else {
            return faulted(frames, FaultKind::MemoryLimit, fi, module, pc);
        };

        macro_rules! save {
            () => {
                *fuel = left;
                if let Some(f) = frames.last_mut() {
                    f.pc = pc as u32;
                }
            };
        }
        macro_rules! fault {
            ($kind:expr) => {{
                *fuel = left;
                return faulted(frames, $kind, fi, module, pc);
            }};
        }
        macro_rules! r {
            ($r:expr) => {
                fr[$r.0 as usize & (N - 1)]
            };
        }
        macro_rules! int {
            ($r:expr) => {
                match r!($r) {
                    Value::Int(x) => x,
                    _ => fault!(FaultKind::TypeConfusion),
                }
            };
        }
        macro_rules! float {
            ($r:expr) => {
                match r!($r) {
                    Value::Float(x) => x,
                    _ => fault!(FaultKind::TypeConfusion),
                }
            };
        }
        // Writing an int over an int stores only the payload: no tag store
        // and no drop of the old value.
        // An out-of-line instruction's result: its fuel left, a fault, or
        // a yield (not run: it starts the thread's next run).
        macro_rules! out_of_line {
            ($call:expr) => {
                match $call {
                    Ok(l) => left = l,
                    Err(Cold::Fault(kind)) => fault!(kind),
                    Err(Cold::Yield) => {
                        pc -= 1;
                        left += 1;
                        save!();
                        return Outcome::OutOfFuel;
                    }
                }
            };
        }
        macro_rules! set_scalar {
            ($kind:ident: $t:ty, $dst:expr, $v:expr) => {{
                let v: $t = $v;
                match &mut r!($dst) {
                    Value::$kind(slot) => *slot = v,
                    other => *other = Value::$kind(v),
                }
            }};
        }
        macro_rules! set_int {
            ($dst:expr, $v:expr) => {
                set_scalar!(Int: i64, $dst, $v)
            };
        }
        macro_rules! set_float {
            ($dst:expr, $v:expr) => {
                set_scalar!(Float: f64, $dst, $v)
            };
        }
        macro_rules! cmp {
            ($dst:expr, $v:expr) => {
                set_int!($dst, $v as i64)
            };
        }
        macro_rules! jump {
            ($off:expr) => {
                pc = (pc as isize + $off as isize) as usize
            };
        }
        macro_rules! arith {
            ($dst:expr, $e:expr) => {
                match $e {
                    Ok(v) => set_int!($dst, v),
                    Err(ops::ArithFault::Overflow) => fault!(FaultKind::Overflow),
                    Err(ops::ArithFault::DivisionByZero) => fault!(FaultKind::DivisionByZero),
                }
            };
        }
        // The instructions a loop head runs from its own dispatch (below),
        // written once: the main dispatch and the loop head both expand
        // this match, each with its own arms for everything else.
        macro_rules! with_head_arms {
            ($ins:expr, { $($rest:tt)* }) => {
                match $ins {
                    Instr::AddI { dst, a, b } => arith!(dst, ops::add_i(int!(a), int!(b))),
                    Instr::SubI { dst, a, b } => arith!(dst, ops::sub_i(int!(a), int!(b))),
                    Instr::MulI { dst, a, b } => arith!(dst, ops::mul_i(int!(a), int!(b))),
                    Instr::AddImm { dst, a, imm } => arith!(dst, ops::add_i(int!(a), imm.0 as i64)),
                    Instr::AddF { dst, a, b } => set_float!(dst, float!(a) + float!(b)),
                    Instr::MulF { dst, a, b } => set_float!(dst, float!(a) * float!(b)),
                    Instr::LoadI { dst, imm } => set_int!(dst, imm.0 as i64),
                    Instr::GetGlobal { dst, g } => r!(dst) = env.globals[g.0 as usize].clone(),
                    Instr::Move { dst, src } => move_reg::<N>(fr, dst, src),
                    $($rest)*
                }
            };
        }
        // After a taken backward jump (a loop's back edge) the next
        // instruction is the loop head. Running it here, from a dispatch
        // of its own, gives the branch predictor a separate history for
        // loop heads; a single shared dispatch mispredicts every iteration
        // of a short loop (BENCHMARKS.md). Only simple instructions that
        // cannot leave the frame are handled; anything else goes round.
        macro_rules! loop_head {
            () => {
                if !PROBE && left > 0 {
                    let head = code[pc];
                    // Past the head while it runs, so that a fault in it
                    // names the head, and charged for it first, as the
                    // main dispatch does, so that a head that faults costs
                    // the same on either path.
                    pc += 1;
                    left -= 1;
                    let mut done = true;
                    with_head_arms!(head, { _ => done = false });
                    if !done {
                        pc -= 1;
                        left += 1;
                    }
                }
            };
        }
        macro_rules! args {
            ($b:expr, $n:expr) => {{
                let s = $b.0 as usize;
                fr[s..s + $n].to_vec()
            }};
        }

        let (callee_index, call_base): (usize, usize) = loop {
            if left == 0 {
                save!();
                return Outcome::OutOfFuel;
            }
            // The probe is asked once per instruction: not again when the
            // run resumes at the instruction it paused before.
            if PROBE && !core::mem::take(stepped) {
                if let Some(p) = env.probe.as_deref_mut() {
                    if p.step(fi, pc as u32, frames.len()) {
                        *stepped = true;
                        save!();
                        return Outcome::Paused;
                    }
                }
            }
            left -= 1;
            let ins = code[pc];
            pc += 1;
            with_head_arms!(ins, {
                // ---- moves and loads
                Instr::LoadK { dst, k } => {
                    r!(dst) = env.program.constant(k.0).clone();
                }
                Instr::SetGlobal { src, g } => env.globals[g.0 as usize] = r!(src).clone(),
                Instr::GetSensor { dst, s } => r!(dst) = env.sensors[s.0 as usize].clone(),

                // ---- integer arithmetic
                Instr::DivI { dst, a, b } => arith!(dst, ops::div_i(int!(a), int!(b))),
                Instr::RemI { dst, a, b } => arith!(dst, ops::rem_i(int!(a), int!(b))),
                Instr::NegI { dst, a } => arith!(dst, ops::neg_i(int!(a))),
                Instr::RemImm { dst, a, imm } => arith!(dst, ops::rem_i(int!(a), imm.0 as i64)),

                // ---- float arithmetic
                Instr::SubF { dst, a, b } => set_float!(dst, float!(a) - float!(b)),
                Instr::DivF { dst, a, b } => set_float!(dst, float!(a) / float!(b)),
                Instr::RemF { dst, a, b } => set_float!(dst, ops::rem_f(float!(a), float!(b))),
                Instr::NegF { dst, a } => set_float!(dst, -float!(a)),
                Instr::MulAddF { dst, a, b } => {
                    let product = float!(a) * float!(b);
                    set_float!(dst, float!(dst) + product)
                }
                Instr::Sqrt { dst, a } => set_float!(dst, ops::sqrt(float!(a))),
                Instr::IntToFloat { dst, a } => set_float!(dst, ops::int_to_float(int!(a))),
                // ---- comparisons
                Instr::EqI { dst, a, b } => cmp!(dst, int!(a) == int!(b)),
                Instr::NeI { dst, a, b } => cmp!(dst, int!(a) != int!(b)),
                Instr::LtI { dst, a, b } => cmp!(dst, int!(a) < int!(b)),
                Instr::LeI { dst, a, b } => cmp!(dst, int!(a) <= int!(b)),
                Instr::EqF { dst, a, b } => cmp!(dst, float!(a) == float!(b)),
                Instr::NeF { dst, a, b } => cmp!(dst, float!(a) != float!(b)),
                Instr::LtF { dst, a, b } => cmp!(dst, float!(a) < float!(b)),
                Instr::LeF { dst, a, b } => cmp!(dst, float!(a) <= float!(b)),
                Instr::Not { dst, a } => cmp!(dst, int!(a) == 0),
                Instr::EqImm { dst, a, imm } => cmp!(dst, int!(a) == imm.0 as i64),
                Instr::NeImm { dst, a, imm } => cmp!(dst, int!(a) != imm.0 as i64),

                // ---- control
                Instr::Jmp { off } => {
                    jump!(off.0);
                    if off.0 < 0 {
                        loop_head!();
                    }
                }
                Instr::JmpIf { cond, off } => {
                    if int!(cond) != 0 {
                        jump!(off.0)
                    }
                }
                Instr::JmpIfNot { cond, off } => {
                    if int!(cond) == 0 {
                        jump!(off.0)
                    }
                }
                Instr::ForLoop { i, n, off } => {
                    // One tag check for the read and the write of `i`.
                    let next = match &mut r!(i) {
                        Value::Int(x) => {
                            let Some(next) = x.checked_add(1) else {
                                fault!(FaultKind::Overflow)
                            };
                            *x = next;
                            next
                        }
                        _ => fault!(FaultKind::TypeConfusion),
                    };
                    if next < int!(n) {
                        jump!(off.0);
                        loop_head!();
                    }
                }
                Instr::LoopInit { c, k } => set_int!(c, k.0 as i64),
                Instr::LoopBack { c, off } => {
                    let n = int!(c) - 1;
                    set_int!(c, n);
                    if n > 0 {
                        jump!(off.0);
                        loop_head!();
                    }
                }
                // ---- records and lists: reads in the hot loop
                Instr::GetField { dst, a, i } => {
                    let v = match &r!(a) {
                        Value::Agg(x) => x.items().get(i.0 as usize).cloned(),
                        _ => None,
                    };
                    match v {
                        Some(v) => r!(dst) = v,
                        None => fault!(FaultKind::TypeConfusion),
                    }
                }
                Instr::Index { dst, a, i } => {
                    let k = int!(i);
                    let v = match &r!(a) {
                        Value::Agg(x) => {
                            match usize::try_from(k).ok().and_then(|k| x.items().get(k)) {
                                Some(v) => Ok(v.clone()),
                                None => Err(x.items().len()),
                            }
                        }
                        _ => fault!(FaultKind::TypeConfusion),
                    };
                    match v {
                        Ok(v) => r!(dst) = v,
                        Err(len) => fault!(FaultKind::IndexOutOfRange { index: k, len }),
                    }
                }
                Instr::Len { dst, a } => {
                    let n = match &r!(a) {
                        Value::Agg(x) => x.items().len() as i64,
                        _ => fault!(FaultKind::TypeConfusion),
                    };
                    set_int!(dst, n);
                }
                Instr::JmpNeImm { a, imm, off } => {
                    if int!(a) != imm.0 as i64 {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::JmpEqImm { a, imm, off } => {
                    if int!(a) == imm.0 as i64 {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::JmpGeImm { a, imm, off } => {
                    if int!(a) >= imm.0 as i64 {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::JmpLeImm { a, imm, off } => {
                    if int!(a) <= imm.0 as i64 {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::Switch { a, lo, n } => {
                    // `x - lo` wraps to a number of `n` or more for every
                    // `x` outside the cases (it is a bijection on i64), so
                    // one unsigned comparison picks the entry.
                    let k = int!(a).wrapping_sub(lo.0 as i64) as u64;
                    let entry = pc + k.min(n.0 as u64) as usize;
                    // The verifier made every entry a `Jmp` in the code.
                    match code[entry] {
                        Instr::Jmp { off } => pc = (entry as isize + 1 + off.0 as isize) as usize,
                        _ => fault!(FaultKind::TypeConfusion),
                    }
                }
                Instr::JmpLtF { a, b, off } => {
                    if float!(a) < float!(b) {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::JmpNotLtF { a, b, off } => {
                    #[allow(clippy::neg_cmp_op_on_partial_ord)]
                    if !(float!(a) < float!(b)) {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::JmpLtI { a, b, off } => {
                    if int!(a) < int!(b) {
                        jump!(off.0);
                        if off.0 < 0 {
                            loop_head!();
                        }
                    }
                }
                Instr::Ret { src } => {
                    let v = core::mem::take(&mut r!(src));
                    *fuel = left;
                    frames.pop();
                    let Some(&caller) = frames.last() else {
                        return Outcome::Finished(Some(v));
                    };
                    // The callee's register 0 is the caller's call base.
                    v.move_to(&mut fr[0]);
                    cur = caller;
                    continue 'frames;
                }
                Instr::RetNone {} => {
                    if func.ret != Type::Unit {
                        fault!(FaultKind::MissingReturn);
                    }
                    *fuel = left;
                    frames.pop();
                    let Some(&caller) = frames.last() else {
                        return Outcome::Finished(None);
                    };
                    cur = caller;
                    continue 'frames;
                }

                // ---- calls
                Instr::Call { f, base: b } => {
                    if frames.len() >= depth {
                        fault!(FaultKind::CallDepth);
                    }
                    save!();
                    break (f.0 as usize, b.0 as usize);
                }
                Instr::CallAsync { x, base: b } => {
                    let def = &module.externs[x.0 as usize];
                    let args = args!(b, def.params.len());
                    // A unit extern's completion carries no value, so it
                    // writes no register: the verifier keeps the base
                    // register's kind across the call, and that must hold.
                    *async_dst = (def.ret != Type::Unit).then_some((base + b.0 as usize) as u32);
                    save!();
                    return Outcome::Async {
                        ext: x.0 as u32,
                        args,
                        within_us: None,
                    };
                }
                Instr::CallAsyncWithin { x, base: b } => {
                    let def = &module.externs[x.0 as usize];
                    let n = def.params.len();
                    let args = args!(b, n);
                    let flag = Reg(b.0 + n.max(1) as u8);
                    let us = int!(flag);
                    *async_dst = (def.ret != Type::Unit).then_some((base + b.0 as usize) as u32);
                    *async_flag = Some((base + flag.0 as usize) as u32);
                    save!();
                    return Outcome::Async {
                        ext: x.0 as u32,
                        args,
                        within_us: Some(us),
                    };
                }
                Instr::CallExtern { x, base: b } => {
                    if let Err(kind) = call_extern(env, &mut fr[..], x.0, b.0 as usize) {
                        fault!(kind);
                    }
                }
                // ---- everything rarer, out of line so that the hot loop
                // keeps its state in machine registers
                Instr::MulDF { .. }
                | Instr::DivDF { .. }
                | Instr::DivDD { .. }
                | Instr::Concat { .. }
                | Instr::ConcatN { .. }
                | Instr::EqS { .. }
                | Instr::NeS { .. }
                | Instr::LtS { .. }
                | Instr::LeS { .. }
                | Instr::CallNative { .. }
                | Instr::Log { .. }
                | Instr::Emit { .. }
                | Instr::Fire { .. }
                | Instr::Edge { .. }
                | Instr::Join { .. }
                | Instr::Suspend { .. }
                | Instr::Resume { .. }
                | Instr::Quit { .. }
                | Instr::Restart { .. }
                | Instr::JoinAt { .. }
                | Instr::SuspendAt { .. }
                | Instr::ResumeAt { .. }
                | Instr::QuitAt { .. }
                | Instr::RestartAt { .. }
                | Instr::MakeRecord { .. }
                | Instr::SetField { .. }
                | Instr::MakeList { .. }
                | Instr::SetIndex { .. }
                | Instr::Push { .. }
                | Instr::Pop { .. }
                // The other list methods go on from `cold` to
                // `lists::method`, out of `cold`'s own body.
                | Instr::EqA { .. }
                | Instr::NeA { .. }
                // The fuel goes in and out by value: a `&mut` to it would
                // keep `left` in memory across the whole loop.
                | Instr::ToStr { .. } => out_of_line!(cold(env, &mut fr[..], ins, left)),

                // Out of line: an arm this size in the loop costs every
                // other instruction (fib 7.7 %, BENCHMARKS.md).
                Instr::Unpack { dst, a, i } => {
                    if let Err(kind) = unpack(&mut fr[..], dst, a, i) {
                        fault!(kind)
                    }
                }

                // The list and map methods past `len`, `push` and `pop`:
                // out of line in a function of their own, so that adding
                // one does not change this loop's code.
                list_methods!() | map_methods!() => {
                    out_of_line!(collections(env, &mut fr[..], ins, left))
                }

                // `g.push(x)`, `g.pop()` on a global: out of line, but
                // apart from `cold`, whose size makes each entry cost more.
                Instr::PushG { .. } | Instr::PopG { .. } => {
                    out_of_line!(global_list(env, &mut fr[..], ins, left))
                }

                // ---- time
                Instr::Wait { d } => {
                    let us = int!(d);
                    save!();
                    return Outcome::Wait(us);
                }
                Instr::WaitTick {} => {
                    save!();
                    return Outcome::WaitTick;
                }
                Instr::WaitSensor { s } => {
                    save!();
                    return Outcome::WaitSensor(u32::from(s.0));
                }
            })
        };
        // A call: the callee's frame starts at the call's base register.
        let nb = base + call_base;
        let need = nb + module.funcs[callee_index].regs as usize;
        if (*live < need || regs.len() < nb + N)
            && !grow::<N>(env.meter, regs, live, charge, need, nb)
        {
            // The call's own instruction is the one that faults (the saved
            // pc is the one after it).
            return faulted(frames, FaultKind::MemoryLimit, fi, module, pc);
        }
        cur = Frame {
            func: callee_index as u32,
            pc: 0,
            base: nb as u32,
        };
        frames.push(cur);
    }
}

/// Brings a call's registers, up to `need`, under the meter and makes its
/// window at `nb`: false if they would pass the memory limit. Out of the
/// loop, whose machine registers it would otherwise crowd; a call to a
/// depth the thread has reached before never comes here.
#[inline(never)]
fn grow<const N: usize>(
    meter: &StrMeter,
    regs: &mut Vec<Value>,
    live: &mut usize,
    charge: &mut value::Charge,
    need: usize,
    nb: usize,
) -> bool {
    if *live < need {
        if !charge.set(meter, need * REGISTER_BYTES) {
            return false;
        }
        *live = need;
    }
    widen(regs, nb + N);
    true
}

/// Makes the registers at least `len` long, with ints.
#[inline(always)]
fn widen(regs: &mut Vec<Value>, len: usize) {
    if regs.len() < len {
        regs.resize(len, Value::Int(0));
    }
}

/// The fault of an arithmetic operation that has no value.
#[inline]
fn arith_fault(e: ops::ArithFault) -> FaultKind {
    match e {
        ops::ArithFault::Overflow => FaultKind::Overflow,
        ops::ArithFault::DivisionByZero => FaultKind::DivisionByZero,
    }
}

/// `Unpack`: each field of the record `R[a][R[i]]` into `R[dst..]`. The
/// list and the record are only read, and no reference count moves; the
/// verifier keeps the list out of the fields' registers.
#[inline(never)]
fn unpack(fr: &mut [Value], dst: Reg, a: Reg, i: Reg) -> Result<(), FaultKind> {
    let (d, l) = (dst.0 as usize, a.0 as usize);
    let k = match fr.get(i.0 as usize) {
        Some(Value::Int(k)) => *k,
        _ => return Err(FaultKind::TypeConfusion),
    };
    // The element's field count, then the list apart from the registers
    // the fields go to.
    let n = unpacked(fr.get(l).ok_or(FaultKind::TypeConfusion)?, k)?.len();
    if d + n > fr.len() {
        return Err(FaultKind::TypeConfusion);
    }
    let (list, out) = if l < d {
        let (lo, hi) = fr.split_at_mut(d);
        (&lo[l], hi.get_mut(..n))
    } else {
        let (lo, hi) = fr.split_at_mut(l);
        (&hi[0], lo.get_mut(d..d + n))
    };
    let (fields, out) = (unpacked(list, k)?, out.ok_or(FaultKind::TypeConfusion)?);
    for (o, v) in out.iter_mut().zip(fields) {
        v.copy_to(o);
    }
    Ok(())
}

/// The fields of the record at `k` in the list `list` (`Unpack`).
#[inline(always)]
fn unpacked(list: &Value, k: i64) -> Result<&[Value], FaultKind> {
    let Value::Agg(list) = list else {
        return Err(FaultKind::TypeConfusion);
    };
    match usize::try_from(k).ok().and_then(|i| list.items().get(i)) {
        Some(Value::Agg(rec)) => Ok(rec.items()),
        Some(_) => Err(FaultKind::TypeConfusion),
        None => Err(FaultKind::IndexOutOfRange {
            index: k,
            len: list.items().len(),
        }),
    }
}

/// `R[dst] := R[src]`.
#[inline(always)]
fn move_reg<const N: usize>(fr: &mut [Value; N], dst: Reg, src: Reg) {
    let (d, s) = (dst.0 as usize & (N - 1), src.0 as usize & (N - 1));
    if d != s {
        let (a, b) = if d < s {
            let (lo, hi) = fr.split_at_mut(s);
            (&mut lo[d], &hi[0])
        } else {
            let (lo, hi) = fr.split_at_mut(d);
            (&mut hi[0], &lo[s])
        };
        b.copy_to(a);
    }
}

/// `CallExtern`: the host's sync extern `x` on the registers from `base`.
/// Out of line, but apart from [`cold`], whose size makes every entry
/// to it cost more.
#[inline(never)]
fn call_extern(env: &mut Env, fr: &mut [Value], x: u16, base: usize) -> Result<(), FaultKind> {
    let module = env.program.module();
    let def = &module.externs[x as usize];
    match env
        .host
        .call_extern(u32::from(x), &fr[base..base + def.params.len()])
    {
        Ok(_) if def.ret == Type::Unit => Ok(()),
        Ok(v) if v.fits_in(def.ret, &module.types) => {
            fr[base] = v;
            Ok(())
        }
        Ok(_) => Err(FaultKind::ExternResult {
            name: def.name.clone(),
        }),
        Err(message) => Err(FaultKind::Extern {
            name: def.name.clone(),
            message,
        }),
    }
}

/// Spends `work` of the fuel `left` on an instruction's work on an
/// aggregate (`rpl_bytecode::work`): a fault if it passes what the thread
/// is ever given at once, a yield if only what is left now.
pub(crate) fn spend(most: u64, left: &mut u64, work: u64) -> Result<(), Cold> {
    let most = most.max(*left);
    if work > most {
        return Err(Cold::Fault(FaultKind::WorkLimit { most }));
    }
    *left = left.checked_sub(work).ok_or(Cold::Yield)?;
    Ok(())
}

/// `PushG` and `PopG`: the global list changed in place, copied (and
/// charged) first only if another value shares it.
#[inline(never)]
fn global_list(env: &mut Env, fr: &mut [Value], ins: Instr, mut fuel: u64) -> Result<u64, Cold> {
    let left = &mut fuel;
    let (g, push) = match ins {
        Instr::PushG { g, src } => (g, Some(src)),
        Instr::PopG { g, .. } => (g, None),
        _ => return Err(FaultKind::TypeConfusion.into()),
    };
    let Some(Value::Agg(x)) = env.globals.get_mut(g.0 as usize) else {
        return Err(FaultKind::TypeConfusion.into());
    };
    let len = x.items().len();
    match push {
        Some(_) if len >= x.cap() as usize => Err(FaultKind::ListFull { cap: x.cap() }.into()),
        None if len == 0 => Err(FaultKind::ListEmpty.into()),
        _ => {
            spend(env.most, left, x.copy_cost())?;
            let items = x.make_mut(env.meter).ok_or(FaultKind::MemoryLimit)?;
            match (ins, push) {
                (_, Some(src)) => items.push(fr[src.0 as usize].clone()),
                (Instr::PopG { dst, .. }, None) => {
                    fr[dst.0 as usize] = items.pop().ok_or(FaultKind::ListEmpty)?;
                }
                _ => {}
            }
            Ok(fuel)
        }
    }
}

/// The instructions that are not worth a place in the hot loop.
#[inline(never)]
fn cold(env: &mut Env, fr: &mut [Value], ins: Instr, mut fuel: u64) -> Result<u64, Cold> {
    let left = &mut fuel;
    let module = env.program.module();
    fn int(v: &Value) -> Result<i64, FaultKind> {
        match v {
            Value::Int(x) => Ok(*x),
            _ => Err(FaultKind::TypeConfusion),
        }
    }
    fn float(v: &Value) -> Result<f64, FaultKind> {
        match v {
            Value::Float(x) => Ok(*x),
            _ => Err(FaultKind::TypeConfusion),
        }
    }
    fn text(v: &Value) -> Result<&str, FaultKind> {
        match v {
            Value::Str(s) => Ok(s.as_str()),
            _ => Err(FaultKind::TypeConfusion),
        }
    }
    let reg = |r: rpl_bytecode::instr::Reg| r.0 as usize;
    let window = |fr: &[Value], b: rpl_bytecode::instr::Reg, n: usize| {
        fr[b.0 as usize..b.0 as usize + n].to_vec()
    };
    // The items of the aggregate in `v`, to write: copied first if shared,
    // the copy charged one unit per item.
    let meter = env.meter;
    let most = env.most;
    fn items<'v>(
        v: &'v mut Value,
        meter: &StrMeter,
        most: u64,
        left: &mut u64,
    ) -> Result<&'v mut Vec<Value>, Cold> {
        match v {
            Value::Agg(a) => {
                spend(most, left, a.copy_cost())?;
                a.make_mut(meter).ok_or(Cold::Fault(FaultKind::MemoryLimit))
            }
            _ => Err(Cold::Fault(FaultKind::TypeConfusion)),
        }
    }
    match ins {
        Instr::MakeRecord { dst, t } => {
            let Some(TypeDef::Record { fields, .. }) = module.types.get(t.0 as usize) else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let n = fields.len();
            let v = env
                .meter
                .make_agg(window(fr, dst, n), n as u16)
                .ok_or(FaultKind::MemoryLimit)?;
            fr[reg(dst)] = Value::Agg(v);
        }
        Instr::MakeList { dst, t } => {
            // An empty list, or an empty map.
            let Some((_, cap)) = module.types.get(t.0 as usize).and_then(TypeDef::items) else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let v = env
                .meter
                .make_agg(Vec::new(), cap)
                .ok_or(FaultKind::MemoryLimit)?;
            fr[reg(dst)] = Value::Agg(v);
        }
        Instr::SetField { a, i, src } => {
            let v = fr[reg(src)].clone();
            let it = items(&mut fr[reg(a)], meter, most, left)?;
            *it.get_mut(i.0 as usize).ok_or(FaultKind::TypeConfusion)? = v;
        }
        Instr::SetIndex { a, i, src } => {
            let k = int(&fr[reg(i)])?;
            let v = fr[reg(src)].clone();
            let it = items(&mut fr[reg(a)], meter, most, left)?;
            let len = it.len();
            match usize::try_from(k).ok().and_then(|k| it.get_mut(k)) {
                Some(slot) => *slot = v,
                None => return Err(FaultKind::IndexOutOfRange { index: k, len }.into()),
            }
        }
        Instr::Push { a, src } => {
            let cap = match &fr[reg(a)] {
                Value::Agg(x) if x.items().len() < x.cap() as usize => x.cap(),
                Value::Agg(x) => return Err(FaultKind::ListFull { cap: x.cap() }.into()),
                _ => return Err(FaultKind::TypeConfusion.into()),
            };
            let v = fr[reg(src)].clone();
            let it = items(&mut fr[reg(a)], meter, most, left)?;
            debug_assert!(it.len() < cap as usize);
            it.push(v);
        }
        Instr::Pop { dst, a } => {
            if matches!(&fr[reg(a)], Value::Agg(x) if x.items().is_empty()) {
                return Err(FaultKind::ListEmpty.into());
            }
            let v = items(&mut fr[reg(a)], meter, most, left)?
                .pop()
                .ok_or(FaultKind::ListEmpty)?;
            fr[reg(dst)] = v;
        }
        Instr::EqA { dst, a, b } | Instr::NeA { dst, a, b } => {
            if !matches!((&fr[reg(a)], &fr[reg(b)]), (Value::Agg(_), Value::Agg(_))) {
                return Err(FaultKind::TypeConfusion.into());
            }
            // Compared within the most the thread is ever given, then
            // charged what it visited (`rpl_bytecode::work`).
            let given = most.max(*left);
            let mut w = given;
            let eq = value::eq_within(&fr[reg(a)], &fr[reg(b)], &mut w)
                .ok_or(FaultKind::WorkLimit { most: given })?;
            spend(most, left, given - w)?;
            let v = if matches!(ins, Instr::EqA { .. }) {
                eq
            } else {
                !eq
            };
            fr[reg(dst)] = Value::Int(v as i64);
        }
        Instr::ToStr { dst, t } => {
            let Some(d) = module.types.get(t.0 as usize) else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let ty = d.as_type(t.0);
            // Built within the string room and the fuel, never past them;
            // each value written costs `TEXT_UNITS`.
            let given = most.max(*left);
            let values = given / TEXT_UNITS;
            let mut w = values;
            let text = fr[reg(dst)]
                .text_within(ty, &module.types, env.meter.room(), &mut w)
                .map_err(|short| match short {
                    value::Short::Work => FaultKind::WorkLimit { most: given },
                    value::Short::Bytes => FaultKind::StringLimit,
                })?;
            spend(most, left, (values - w) * TEXT_UNITS)?;
            fr[reg(dst)] = Value::Str(env.meter.make(text).ok_or(FaultKind::StringLimit)?);
        }
        Instr::MulDF { dst, a, b } => {
            let v = ops::mul_df(int(&fr[reg(a)])?, float(&fr[reg(b)])?).map_err(arith_fault)?;
            fr[reg(dst)] = Value::Int(v);
        }
        Instr::DivDF { dst, a, b } => {
            let v = ops::div_df(int(&fr[reg(a)])?, float(&fr[reg(b)])?).map_err(arith_fault)?;
            fr[reg(dst)] = Value::Int(v);
        }
        Instr::DivDD { dst, a, b } => {
            fr[reg(dst)] = Value::Float(ops::div_dd(int(&fr[reg(a)])?, int(&fr[reg(b)])?));
        }
        Instr::Concat { dst, a, b } => {
            let (x, y) = (text(&fr[reg(a)])?, text(&fr[reg(b)])?);
            let mut s = String::with_capacity(x.len() + y.len());
            s.push_str(x);
            s.push_str(y);
            fr[reg(dst)] = Value::Str(env.meter.make(s).ok_or(FaultKind::StringLimit)?);
        }
        Instr::ConcatN { dst, base, count } => {
            // In the frame: the verifier's window rule.
            let parts = fr
                .get(reg(base)..reg(base) + count.0 as usize)
                .ok_or(FaultKind::TypeConfusion)?;
            let mut len = 0usize;
            for p in parts {
                len += text(p)?.len();
            }
            // Refused before anything is built, as `Concat` is by `make`.
            if len > env.meter.room() {
                return Err(FaultKind::StringLimit.into());
            }
            let mut s = String::with_capacity(len);
            for p in parts {
                s.push_str(text(p)?);
            }
            fr[reg(dst)] = Value::Str(env.meter.make(s).ok_or(FaultKind::StringLimit)?);
        }
        Instr::EqS { dst, a, b }
        | Instr::NeS { dst, a, b }
        | Instr::LtS { dst, a, b }
        | Instr::LeS { dst, a, b } => {
            let (x, y) = (text(&fr[reg(a)])?, text(&fr[reg(b)])?);
            let v = match ins {
                Instr::EqS { .. } => x == y,
                Instr::NeS { .. } => x != y,
                Instr::LtS { .. } => x < y,
                _ => x <= y,
            };
            fr[reg(dst)] = Value::Int(v as i64);
        }
        Instr::CallNative { n, base: b } => {
            let imp = &module.natives[n.0 as usize];
            let s = reg(b);
            let v = (env.natives[n.0 as usize].0)(&fr[s..s + imp.params.len()], &env.cx)
                .map_err(FaultKind::from_native)?;
            if imp.ret != Type::Unit {
                fr[s] = v;
            }
        }
        Instr::Log { base: b, count } => {
            // Metered before anything is built, so that a huge line never
            // exists: the limit is per tick, over every thread's log.
            let room = env
                .limits
                .log_bytes
                .saturating_sub(env.effects.logged_in_tick);
            let mut line = String::new();
            for (i, v) in fr[reg(b)..reg(b) + count.0 as usize].iter().enumerate() {
                let sep = usize::from(i > 0);
                let piece = match v {
                    Value::Str(t) => alloc::borrow::Cow::Borrowed(t.as_str()),
                    other => alloc::borrow::Cow::Owned(other.display(Type::Int).to_string()),
                };
                if line.len() + sep + piece.len() > room {
                    return Err(FaultKind::LogLimit.into());
                }
                if sep == 1 {
                    line.push(' ');
                }
                line.push_str(&piece);
            }
            env.effects.logged_in_tick += line.len();
            env.host.log(line);
        }
        Instr::Emit { e, base: b } => {
            if env.effects.queued_in_tick >= env.limits.queued_events {
                return Err(FaultKind::EventQueueFull.into());
            }
            env.effects.queued_in_tick += 1;
            let n = module.events[e.0 as usize].outputs.len();
            env.effects.emitted.push((e.0 as u32, window(fr, b, n)));
        }
        Instr::Fire { e, base: b } if env.effects.fired.is_none() => {
            let n = module.events[e.0 as usize].outputs.len();
            env.effects.fired = Some((e.0 as u32, window(fr, b, n)));
        }
        Instr::Edge { r, site } => {
            let now = int(&fr[reg(r)])? != 0;
            let was = core::mem::replace(&mut env.sites[site.0 as usize], now);
            fr[reg(r)] = Value::Int((now && !was) as i64);
        }
        Instr::Join { b, base: ab } => {
            let n = module.behaviours[b.0 as usize].params.len();
            let args = window(fr, ab, n);
            env.effects
                .ops
                .push(Op::Join(Who::Behaviour(b.0 as u32), args));
        }
        Instr::Suspend { b } => env
            .effects
            .ops
            .push(Op::Suspend(Who::Behaviour(b.0 as u32))),
        Instr::Resume { b } => env.effects.ops.push(Op::Resume(Who::Behaviour(b.0 as u32))),
        Instr::Quit { b } => env.effects.ops.push(Op::Quit(Who::Behaviour(b.0 as u32))),
        Instr::Restart { b, base: ab } => {
            let n = module.behaviours[b.0 as usize].params.len();
            let args = window(fr, ab, n);
            env.effects
                .ops
                .push(Op::Restart(Who::Behaviour(b.0 as u32), args));
        }
        Instr::JoinAt { b, base: ab } | Instr::RestartAt { b, base: ab } => {
            let n = module.behaviours[b.0 as usize].params.len();
            let who = instance(module, b.0, &fr[reg(ab) + n])?;
            let args = window(fr, ab, n);
            env.effects.ops.push(match ins {
                Instr::JoinAt { .. } => Op::Join(who, args),
                _ => Op::Restart(who, args),
            });
        }
        Instr::SuspendAt { b, k } => {
            let who = instance(module, b.0, &fr[reg(k)])?;
            env.effects.ops.push(Op::Suspend(who));
        }
        Instr::ResumeAt { b, k } => {
            let who = instance(module, b.0, &fr[reg(k)])?;
            env.effects.ops.push(Op::Resume(who));
        }
        Instr::QuitAt { b, k } => {
            let who = instance(module, b.0, &fr[reg(k)])?;
            env.effects.ops.push(Op::Quit(who));
        }
        _ => {}
    }
    Ok(fuel)
}

/// The list and map methods, handed on by kind.
#[inline(never)]
#[cold]
fn collections(env: &mut Env, fr: &mut [Value], ins: Instr, mut fuel: u64) -> Result<u64, Cold> {
    let (meter, most, left) = (env.meter, env.most, &mut fuel);
    match ins {
        list_methods!() => crate::lists::method(meter, most, fr, ins, left)?,
        _ => crate::maps::method(meter, most, fr, ins, left)?,
    }
    Ok(fuel)
}

/// Instance `k` of behaviour `b` as an operation names it: a fault unless
/// `0 <= k <` its instance bound.
fn instance(module: &rpl_bytecode::Module, b: u16, k: &Value) -> Result<Who, FaultKind> {
    let Value::Int(k) = *k else {
        return Err(FaultKind::TypeConfusion);
    };
    let bound = module.behaviours[b as usize].instances;
    u16::try_from(k)
        .ok()
        .and_then(|k| module.slot(u32::from(b), k))
        .filter(|_| bound > 0)
        .map(Who::Instance)
        .ok_or(FaultKind::NoInstance { k, bound })
}

/// Ends a thread with a fault. Out of line and cold, so that the hot loop
/// stays small.
#[cold]
#[inline(never)]
fn faulted(
    frames: &mut Vec<Frame>,
    kind: FaultKind,
    fi: u32,
    module: &rpl_bytecode::Module,
    pc: usize,
) -> Outcome {
    let at = pc.saturating_sub(1);
    frames.clear();
    let func = &module.funcs[fi as usize];
    let line = func.line_at(at);
    // In a program of several files, the line of the file it is in.
    let (file, line) = match line.and_then(|l| module.file_line(l)) {
        Some((name, l)) => (Some(name.to_owned()), Some(l)),
        None => (None, line),
    };
    Outcome::Faulted(Fault {
        kind,
        func: fi,
        pc: at as u32,
        line,
        file,
        func_name: func.name.clone(),
    })
}
