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
use rpl_bytecode::instr::Instr;
use rpl_bytecode::module::*;
use rpl_bytecode::Value;

mod code;
mod debug;
mod kinds;
mod tables;
use code::*;
use kinds::*;
use tables::*;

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
    /// A line table or a local's debug information is malformed.
    DebugInfo,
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
            Rule::DebugInfo => "malformed debug information (line table or locals)",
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

    /// Every constant, as values.
    pub(crate) fn constants(&self) -> &[Value] {
        &self.inner.consts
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
        debug::check_debug(m, i as u32, f)?;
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
