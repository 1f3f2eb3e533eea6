//! Watching a run instruction by instruction, for a debugger.
//!
//! A [`Probe`] set on a VM ([`crate::Vm::set_probe`]) is told which code
//! starts running and is asked before every instruction whether to pause
//! there. A pause returns to the scheduler with the thread's state saved,
//! hands the probe a read-only [`Pause`] of the whole VM, and resumes the
//! same instruction: a probed run does what an unprobed one does,
//! instruction for instruction and fuel for fuel. Without a probe the
//! interpreter runs its own copy of the loop, with no check at all.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::sched::Vm;
use crate::thread::Thread;
use rpl_bytecode::Value;

/// The code a probed thread runs for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Runner {
    /// Behaviour `b`'s body (by behaviour index: an instance's slot).
    Behaviour(u32),
    /// Bounded code outside any behaviour's body: a rule's guard and
    /// handler, a detector, a hook, a `when` condition.
    Bounded,
}

/// What a debugger watches a run with.
pub trait Probe: Send {
    /// `who` starts or resumes running.
    fn enter(&mut self, who: Runner) {
        let _ = who;
    }

    /// Instruction `pc` of function `func` is about to run, `depth` frames
    /// deep (1 for the outermost): `true` pauses before it.
    fn step(&mut self, func: u32, pc: u32, depth: usize) -> bool;

    /// The run paused where [`Probe::step`] asked.
    fn paused(&mut self, at: &Pause<'_>) {
        let _ = at;
    }
}

/// A paused VM, read-only: the running thread and everything else.
pub struct Pause<'a> {
    /// Who runs.
    pub who: Runner,
    /// Its thread, paused before the instruction the probe stopped at.
    pub thread: &'a Thread,
    /// The VM, for the other behaviours, globals and sensors.
    pub vm: &'a Vm,
}

/// One frame of a thread, outermost first.
#[derive(Clone, Copy, Debug)]
pub struct FrameView<'a> {
    /// The function.
    pub func: u32,
    /// The instruction it is at: the next to run in the innermost frame,
    /// the call in the others.
    pub pc: u32,
    /// Its registers.
    pub regs: &'a [Value],
}

impl Thread {
    /// The thread's frames, outermost first; none for a thread that is
    /// not running anything.
    pub fn frames(&self) -> impl Iterator<Item = FrameView<'_>> {
        let n = self.frames.len();
        self.frames.iter().enumerate().map(move |(i, f)| {
            let base = f.base as usize;
            // A frame reaches up to the next one's base (its arguments),
            // the top one to the end of the registers in use.
            let end = match self.frames.get(i + 1) {
                Some(next) if i + 1 < n => (next.base as usize).max(base),
                _ => self.regs.len(),
            };
            // The call in an outer frame is the instruction before its
            // return address.
            let pc = if i + 1 < n {
                f.pc.saturating_sub(1)
            } else {
                f.pc
            };
            FrameView {
                func: f.func,
                pc,
                regs: self.regs.get(base..end).unwrap_or(&[]),
            }
        })
    }
}
