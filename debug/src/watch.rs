//! The probe a re-run tick is watched with: it lists the tick's stops,
//! pauses where a snapshot is wanted, and where a condition must be read.

use crate::eval;
use crate::position::{Pos, Stop};
use crate::snapshot::{frames, Snapshot};
use rpl_bytecode::instr::Instr;
use rpl_vm::probe::{Pause, Probe, Runner};
use rpl_vm::Verified;
use std::sync::{Arc, Mutex};

/// What an instruction does that a breakpoint can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// It makes event `0` occur (`fire` in its detector, `emit`).
    Occurs(u32),
    /// It joins or restarts behaviour `0`.
    Joins(u32),
    /// It suspends, resumes or quits behaviour `0`.
    Names(u32),
}

/// What instruction `i` does that a breakpoint can name.
pub fn mark_of(i: Instr) -> Option<Mark> {
    Mark::of(i)
}

impl Mark {
    fn of(i: Instr) -> Option<Mark> {
        Some(match i {
            Instr::Emit { e, .. } | Instr::Fire { e, .. } => Mark::Occurs(e.0.into()),
            Instr::Join { b, .. }
            | Instr::Restart { b, .. }
            | Instr::JoinAt { b, .. }
            | Instr::RestartAt { b, .. } => Mark::Joins(b.0.into()),
            Instr::Suspend { b }
            | Instr::Resume { b }
            | Instr::Quit { b }
            | Instr::SuspendAt { b, .. }
            | Instr::ResumeAt { b, .. }
            | Instr::QuitAt { b, .. } => Mark::Names(b.0.into()),
            _ => return None,
        })
    }
}

/// A step the watch listed: a line stop, or an instruction a breakpoint
/// can name (or both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Seen {
    /// Where, and in what.
    pub stop: Stop,
    /// Whether it starts a line (stepping moves between these).
    pub line_stop: bool,
    /// What it does, if a breakpoint can name it.
    pub mark: Option<Mark>,
    /// For a stop on a line with a conditional breakpoint: whether the
    /// condition held there.
    pub held: Option<bool>,
}

/// The watch's state, shared with the probe inside the VM.
pub struct Watch {
    program: Verified,
    tick: u64,
    step: u64,
    run: Option<u32>,
    who: Runner,
    last: Option<(usize, u32, u32)>,
    first: bool,
    /// What the tick did, in order.
    pub seen: Vec<Seen>,
    /// Take a snapshot before this step.
    pub capture_at: Option<u64>,
    /// The snapshot taken.
    pub snapshot: Option<Snapshot>,
    /// The tick's event records, for the snapshot.
    pub events: Vec<String>,
    /// Conditions to read at the line stops of their (joined) lines.
    pub conditions: Vec<(u32, String)>,
    /// Conditions that did not read: the first message.
    pub cond_error: Option<String>,
    /// Whether the pause in progress is for a condition.
    for_condition: bool,
    /// The stop a move is looking for: the first that passes is
    /// captured (`snapshot`, `found`), and the tick runs on unwatched.
    pub goal: Option<Goal>,
    /// The stop the goal found.
    pub found: Option<Seen>,
}

/// A move's test of a stop.
pub type Goal = Box<dyn FnMut(&Seen) -> bool + Send>;

impl Watch {
    /// A watch of tick `tick` of a run of `program`.
    pub fn new(program: Verified, tick: u64) -> Watch {
        Watch {
            program,
            tick,
            step: 0,
            run: None,
            who: Runner::Bounded,
            last: None,
            first: false,
            seen: Vec::new(),
            capture_at: None,
            snapshot: None,
            events: Vec::new(),
            conditions: Vec::new(),
            cond_error: None,
            for_condition: false,
            goal: None,
            found: None,
        }
    }
}

/// The probe: a handle on a shared [`Watch`].
pub struct Watcher(pub Arc<Mutex<Watch>>);

impl Probe for Watcher {
    fn enter(&mut self, who: Runner) {
        if let Ok(mut w) = self.0.lock() {
            w.run = Some(w.run.map_or(0, |r| r + 1));
            w.who = who;
            w.last = None;
            w.first = true;
        }
    }

    fn step(&mut self, func: u32, pc: u32, depth: usize) -> bool {
        let Ok(mut w) = self.0.lock() else {
            return false;
        };
        let step = w.step;
        w.step += 1;
        let (line, mark) = {
            let f = &w.program.module().funcs[func as usize];
            let line = f.line_at(pc as usize).unwrap_or(0);
            (line, f.code.get(pc as usize).copied().and_then(Mark::of))
        };
        let here = (depth, func, line);
        let line_stop = line != 0 && (w.first || w.last != Some(here));
        if line != 0 {
            w.last = Some(here);
        }
        let first = w.first && line_stop;
        if line_stop {
            w.first = false;
        }
        let capture = w.capture_at == Some(step);
        let condition = line_stop && w.conditions.iter().any(|c| c.0 == line);
        if line_stop || mark.is_some() {
            let stop = Stop {
                pos: Pos {
                    tick: w.tick,
                    step: Some(step),
                },
                who: w.who,
                run: w.run.unwrap_or(0),
                func,
                pc,
                depth,
                line,
                first,
            };
            w.seen.push(Seen {
                stop,
                line_stop,
                mark,
                held: None,
            });
        }
        w.for_condition = condition;
        // A goal is tested here unless the stop's condition must be read
        // first (in `paused`).
        let mut found = false;
        if !condition && w.found.is_none() && (line_stop || mark.is_some()) {
            if let (Some(seen), Some(goal)) = (w.seen.last().copied(), w.goal.as_mut()) {
                if goal(&seen) {
                    w.found = Some(seen);
                    w.capture_at = Some(step);
                    found = true;
                }
            }
        }
        capture || condition || found
    }

    fn paused(&mut self, at: &Pause<'_>) {
        let Ok(mut w) = self.0.lock() else {
            return;
        };
        let step = w.step - 1;
        let m = at.vm.module();
        if w.for_condition {
            // The frame's locals, then the globals, then the sensors.
            let snap = Snapshot::capture(at.vm, Pos::start(w.tick), None, Vec::new());
            let top = frames(m, at.thread, true);
            let locals = top.first().map_or(&[][..], |f| &f.locals[..]);
            let line = w.seen.last().map_or(0, |s| s.stop.line);
            let conds: Vec<String> = w
                .conditions
                .iter()
                .filter(|c| c.0 == line)
                .map(|c| c.1.clone())
                .collect();
            let mut held = false;
            for c in conds {
                match eval::eval(&c, &[locals, &snap.globals, &snap.sensors], m) {
                    Ok(v) => held |= eval::holds(&v),
                    Err(e) => {
                        if w.cond_error.is_none() {
                            w.cond_error = Some(format!("the condition `{c}`: {e}"));
                        }
                    }
                }
            }
            if let Some(s) = w.seen.last_mut() {
                s.held = Some(held);
            }
            if w.found.is_none() {
                if let (Some(seen), Some(goal)) = (w.seen.last().copied(), w.goal.as_mut()) {
                    if goal(&seen) {
                        w.found = Some(seen);
                        w.capture_at = Some(step);
                    }
                }
            }
        }
        if w.capture_at == Some(step) {
            let pos = Pos {
                tick: w.tick,
                step: Some(step),
            };
            let events = std::mem::take(&mut w.events);
            w.snapshot = Some(Snapshot::capture(
                at.vm,
                pos,
                Some((at.who, at.thread)),
                events,
            ));
        }
    }
}
