//! A debug session over a record: where it is, and the moves.

use crate::breakpoints::Breakpoints;
use crate::position::Pos;
use crate::snapshot::Snapshot;
use crate::watch::{Goal, Mark, Seen, Watch, Watcher};
use crate::DebugError;
use rpl_bytecode::Module;
use rpl_harness::record::{Record, Replayer};
use rpl_vm::probe::Runner;
use rpl_vm::Verified;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// A checkpoint is taken every this many re-run ticks that ran code, so
/// that a move re-runs at most this many ticks to reach a position.
pub const CHECKPOINT_EVERY: u64 = 64;

/// The most checkpoints a session keeps: past it, every other one goes
/// and the spacing doubles, so memory stays bounded on any run.
pub const MAX_CHECKPOINTS: usize = 1024;

/// A move, forwards or back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Move {
    /// To the next breakpoint.
    Continue,
    /// To the thread's next line, into calls; on a line that joins `$B`,
    /// into `$B`'s first line.
    StepIn,
    /// To the thread's next line in this frame or an outer one.
    StepOver,
    /// To the thread's next line in an outer frame (for a behaviour's
    /// body: its next run).
    StepOut,
    /// To the start of the next tick.
    Tick,
}

/// Why a move stopped where it did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Why {
    /// The move was done.
    Step,
    /// A breakpoint: what it names.
    Breakpoint(String),
    /// The run's start: there is nothing before.
    Start,
    /// The run's end: there is nothing after.
    End,
}

/// Where a move stopped, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Stopped {
    /// Why.
    pub why: Why,
    /// Where.
    pub pos: Pos,
    /// The thread the stop is in (`None` at a tick's start).
    pub who: Option<Runner>,
}

/// A recorded run being debugged.
pub struct Session {
    program: Verified,
    rec: Record,
    /// A replay at the start of some tick, kept for the next run that
    /// starts at or after it.
    replay: Option<Replayer>,
    snap: Snapshot,
    /// The stop at the position (`None` at a tick's start).
    at: Option<Seen>,
    /// The breakpoints.
    pub breakpoints: Breakpoints,
    /// Re-run ticks, for the cost of a move (`ticks_run`).
    ticks_run: u64,
    /// Replays at the starts of ticks, kept (`Replayer::fork`): the runs
    /// start from the latest before where they go.
    checkpoints: BTreeMap<u64, Replayer>,
    /// Ticks the kept replay has run since the last checkpoint.
    since: u64,
    /// A checkpoint every this many re-run ticks that ran code.
    every: u64,
    /// The most checkpoints kept.
    max: usize,
}

fn replay_error(e: impl std::fmt::Display) -> DebugError {
    DebugError::Replay(e.to_string())
}

impl Session {
    /// A session at the start of tick 0.
    ///
    /// # Errors
    /// A program that does not link as the record's did.
    pub fn new(program: Verified, rec: Record) -> Result<Session, DebugError> {
        let r = Replayer::new(&rec, program.clone()).map_err(replay_error)?;
        let snap = Snapshot::capture(&r.vm, Pos::start(0), None, events_of(&rec, 0));
        Ok(Session {
            program,
            rec,
            replay: Some(r),
            snap,
            at: None,
            breakpoints: Breakpoints::default(),
            ticks_run: 0,
            checkpoints: BTreeMap::new(),
            since: 0,
            every: CHECKPOINT_EVERY,
            max: MAX_CHECKPOINTS,
        })
    }

    /// The program.
    pub fn module(&self) -> &Module {
        self.program.module()
    }

    /// The record.
    pub fn record(&self) -> &Record {
        &self.rec
    }

    /// Where the session is.
    pub fn pos(&self) -> Pos {
        self.snap.pos
    }

    /// What the position shows.
    pub fn snapshot(&self) -> &Snapshot {
        &self.snap
    }

    /// The stop at the position, if it is one (not a tick's start).
    pub fn stop(&self) -> Option<&Seen> {
        self.at.as_ref()
    }

    /// The ticks re-run so far: what the moves cost.
    pub fn ticks_run(&self) -> u64 {
        self.ticks_run
    }

    /// The checkpoints taken, and the bytes their values hold (what the
    /// VMs' meters count: strings, aggregates and registers).
    pub fn checkpoints(&self) -> (usize, usize) {
        let bytes = self
            .checkpoints
            .values()
            .map(|r| r.vm.memory().charged_bytes)
            .sum();
        (self.checkpoints.len(), bytes)
    }

    /// Takes a checkpoint every `k` re-run ticks that ran code (at least
    /// one) instead of every [`CHECKPOINT_EVERY`]: memory traded for the
    /// time a move costs.
    pub fn set_checkpoint_every(&mut self, k: u64) {
        self.every = k.max(1);
    }

    /// Keeps at most `n` checkpoints (at least 2) instead of
    /// [`MAX_CHECKPOINTS`].
    pub fn set_max_checkpoints(&mut self, n: usize) {
        self.max = n.max(2);
    }

    /// Takes a checkpoint of the kept replay if one is due.
    fn checkpoint_if_due(&mut self) -> Result<(), DebugError> {
        if self.since < self.every {
            return Ok(());
        }
        let (r, rec) = self.kept()?;
        let t = r.vm.tick_number();
        let cp = r.fork(rec).map_err(replay_error)?;
        self.checkpoints.insert(t, cp);
        self.since = 0;
        // Bounded memory: when full, every other checkpoint goes, and the
        // spacing doubles.
        if self.checkpoints.len() > self.max {
            let mut i = 0;
            self.checkpoints.retain(|_, _| {
                i += 1;
                i % 2 == 0
            });
            self.every = self.every.saturating_mul(2);
        }
        Ok(())
    }

    /// A replay at the start of `tick` (or of the record's end, if it is
    /// past it): the kept one if it is not past `tick`, else a new one.
    fn replay_at(&mut self, tick: u64) -> Result<(), DebugError> {
        let tick = tick.min(self.rec.ticks);
        let reuse = self
            .replay
            .as_ref()
            .is_some_and(|r| r.vm.tick_number() <= tick);
        if !reuse {
            self.replay =
                Some(Replayer::new(&self.rec, self.program.clone()).map_err(replay_error)?);
        }
        let Some(r) = self.replay.as_mut() else {
            return Err(DebugError::Replay("no replay".into()));
        };
        loop {
            let at = r.advance_to(&self.rec, tick);
            if at >= tick {
                break;
            }
            r.step(&self.rec).map_err(replay_error)?;
            self.ticks_run += 1;
        }
        Ok(())
    }

    /// The kept replay (after `replay_at`).
    fn kept(&mut self) -> Result<(&mut Replayer, &Record), DebugError> {
        match self.replay.as_mut() {
            Some(r) => Ok((r, &self.rec)),
            None => Err(DebugError::Replay("no replay".into())),
        }
    }

    /// Runs tick `tick` (from its start) under `watch`; returns it.
    fn watch_tick(&mut self, tick: u64, mut watch: Watch) -> Result<Watch, DebugError> {
        watch.events = events_of(&self.rec, tick);
        watch.conditions = self.breakpoints.conditions();
        let shared = Arc::new(Mutex::new(watch));
        self.replay_at(tick)?;
        self.checkpoint_if_due()?;
        let (r, rec) = self.kept()?;
        r.vm.set_probe(Some(Box::new(Watcher(shared.clone()))));
        let ran = r.step(rec).map(|_| ());
        r.vm.set_probe(None);
        self.ticks_run += 1;
        self.since += 1;
        ran.map_err(replay_error)?;
        let w = Arc::try_unwrap(shared)
            .map_err(|_| DebugError::Replay("the watch is still shared".into()))?
            .into_inner()
            .map_err(|_| DebugError::Replay("the watch was poisoned".into()))?;
        if let Some(e) = &w.cond_error {
            return Err(DebugError::Bad(e.clone()));
        }
        Ok(w)
    }

    /// Shows `pos`.
    ///
    /// # Errors
    /// A record that does not replay.
    pub fn goto(&mut self, pos: Pos) -> Result<(), DebugError> {
        let tick = pos.tick.min(self.rec.ticks);
        match pos.step {
            Some(step) if tick < self.rec.ticks => {
                let mut w = Watch::new(self.program.clone(), tick);
                w.capture_at = Some(step);
                let w = self.watch_tick(tick, w)?;
                let Some(snap) = w.snapshot else {
                    return Err(DebugError::Bad(format!(
                        "tick {tick} runs fewer than {} instructions",
                        step + 1
                    )));
                };
                self.at = w
                    .seen
                    .iter()
                    .rev()
                    .find(|s| s.stop.pos == snap.pos)
                    .copied();
                self.snap = snap;
            }
            _ => {
                let events = events_of(&self.rec, tick);
                self.replay_at(tick)?;
                let (r, _) = self.kept()?;
                self.snap = Snapshot::capture(&r.vm, Pos::start(tick), None, events);
                self.at = None;
            }
        }
        Ok(())
    }

    /// Moves forward in thread `who` (`None`: the thread of the stop the
    /// session is at).
    ///
    /// # Errors
    /// A record that does not replay, or a condition that does not read.
    pub fn forward_in(&mut self, mv: Move, who: Option<Runner>) -> Result<Stopped, DebugError> {
        self.moving_in(who, |s| s.forward(mv))
    }

    /// [`Session::forward_in`], backwards.
    ///
    /// # Errors
    /// A record that does not replay, or a condition that does not read.
    pub fn back_in(&mut self, mv: Move, who: Option<Runner>) -> Result<Stopped, DebugError> {
        self.moving_in(who, |s| s.back(mv))
    }

    /// `go` from `who`'s stop; a move that fails leaves the stop as it was.
    fn moving_in(
        &mut self,
        who: Option<Runner>,
        go: impl FnOnce(&mut Session) -> Result<Stopped, DebugError>,
    ) -> Result<Stopped, DebugError> {
        let saved = self.at;
        self.at = self.here_in(who);
        let r = go(self);
        if r.is_err() {
            self.at = saved;
        }
        r
    }

    /// The stop a move in `who` starts from: the session's own if it is
    /// `who`'s, else `who` where it is now (its top frame, in no run of
    /// this tick), or a tick's start if `who` has no frames.
    fn here_in(&self, who: Option<Runner>) -> Option<Seen> {
        let Some(who) = who else {
            return self.at;
        };
        if self.at.is_some_and(|s| s.stop.who == who) {
            return self.at;
        }
        let t = self.snap.thread(who)?;
        let f = t.frames.first()?;
        Some(Seen {
            stop: crate::position::Stop {
                pos: self.pos(),
                who,
                run: u32::MAX,
                func: f.func,
                pc: f.pc,
                depth: t.frames.len(),
                line: f.joined,
                first: false,
            },
            line_stop: true,
            mark: None,
            held: None,
        })
    }

    /// Moves forward.
    ///
    /// # Errors
    /// A record that does not replay, or a condition that does not read.
    pub fn forward(&mut self, mv: Move) -> Result<Stopped, DebugError> {
        let from = self.pos();
        let end = self.rec.ticks;
        if from.tick >= end {
            return Ok(self.stopped(Why::End));
        }
        if mv == Move::Tick {
            self.goto(Pos::start(from.tick + 1))?;
            return Ok(self.stopped(if from.tick + 1 >= end {
                Why::End
            } else {
                Why::Step
            }));
        }
        let m = self.program.module().clone();
        let here = self.at;
        let bps = self.breakpoints.clone();
        let mut why = String::new();
        let mut tick = from.tick;
        loop {
            // The tick's start is a stop of its own, past the position.
            if Pos::start(tick) > from {
                let events = events_of(&self.rec, tick);
                if let (Move::Continue, Some(b)) = (mv, bps.at_tick(tick, &events, &m)) {
                    self.goto(Pos::start(tick))?;
                    return Ok(self.stopped(Why::Breakpoint(b)));
                }
            }
            let mut w = Watch::new(self.program.clone(), tick);
            let (bps2, m2) = (bps.clone(), m.clone());
            let hit = Arc::new(Mutex::new(String::new()));
            let hit2 = hit.clone();
            let goal: Goal = Box::new(move |x: &Seen| {
                if x.stop.pos <= from {
                    return false;
                }
                if mv == Move::Continue {
                    return match bps2.hit(x, &m2) {
                        Some(b) => {
                            if let Ok(mut h) = hit2.lock() {
                                *h = b;
                            }
                            true
                        }
                        None => false,
                    };
                }
                steps_to(mv, here.as_ref(), x, &m2)
            });
            w.goal = Some(goal);
            let w = self.watch_tick(tick, w)?;
            if let (Some(found), Some(snap)) = (w.found, w.snapshot) {
                self.snap = snap;
                self.at = Some(found);
                if let Ok(h) = hit.lock() {
                    why.clone_from(&h);
                }
                return Ok(self.stopped(if mv == Move::Continue {
                    Why::Breakpoint(why)
                } else {
                    Why::Step
                }));
            }
            // A state change no stop of the tick showed: at the next
            // tick's start.
            if mv == Move::Continue && tick < end {
                if let Some(b) = bps.after_tick(&records_of(&self.rec, tick), &m) {
                    self.goto(Pos::start(tick + 1))?;
                    return Ok(self.stopped(Why::Breakpoint(b)));
                }
            }
            // The next tick with work, or a tick breakpoint before it.
            let cap = match mv {
                Move::Continue => bps.next_tick_after(tick).unwrap_or(end).min(end),
                _ => end,
            };
            self.replay_at(tick + 1)?;
            let (r, rec) = self.kept()?;
            let next = r.advance_to(rec, cap);
            if next >= end {
                self.goto(Pos::start(end))?;
                return Ok(self.stopped(Why::End));
            }
            tick = next;
        }
    }

    /// Moves back: to the last stop before the position that the move
    /// would have reached going forward, re-running from the start.
    ///
    /// # Errors
    /// A record that does not replay, or a condition that does not read.
    pub fn back(&mut self, mv: Move) -> Result<Stopped, DebugError> {
        let to = self.pos();
        if mv == Move::Tick {
            let t = if to.step.is_some() {
                to.tick
            } else {
                to.tick.saturating_sub(1)
            };
            self.goto(Pos::start(t))?;
            return Ok(self.stopped(if t == 0 && to.step.is_none() {
                Why::Start
            } else {
                Why::Step
            }));
        }
        let m = self.program.module().clone();
        let here = self.at;
        let bps = self.breakpoints.clone();
        // Windows back from the position, each from a checkpoint: the
        // last stop in the nearest window that has one.
        let mut hi = to;
        loop {
            let from = self
                .checkpoints
                .range(..=hi.tick)
                .map(|(&t, _)| t)
                .rfind(|&t| Pos::start(t) < hi)
                .unwrap_or(0);
            let mut best: Option<(Pos, Option<String>)> = None;
            self.replay_at(from)?;
            let mut tick = self.kept()?.0.vm.tick_number();
            while tick <= hi.tick && tick < self.rec.ticks {
                let events = events_of(&self.rec, tick);
                if Pos::start(tick) < hi {
                    if let (Move::Continue, Some(b)) = (mv, bps.at_tick(tick, &events, &m)) {
                        best = Some((Pos::start(tick), Some(b)));
                    }
                }
                let w = self.watch_tick(tick, Watch::new(self.program.clone(), tick))?;
                for x in w.seen.iter().filter(|x| x.stop.pos < hi) {
                    let hit = match mv {
                        Move::Continue => bps.hit(x, &m).map(Some),
                        _ => steps_back_to(mv, here.as_ref(), x, &m).then_some(None),
                    };
                    if let Some(why) = hit {
                        best = Some((x.stop.pos, why));
                    }
                }
                if mv == Move::Continue && Pos::start(tick + 1) < hi {
                    if let Some(b) = bps.after_tick(&records_of(&self.rec, tick), &m) {
                        best = Some((Pos::start(tick + 1), Some(b)));
                    }
                }
                if tick >= hi.tick {
                    break;
                }
                let cap = bps.next_tick_after(tick).unwrap_or(hi.tick).min(hi.tick);
                self.replay_at(tick + 1)?;
                let (r, rec) = self.kept()?;
                tick = r.advance_to(rec, cap.max(tick + 1));
            }
            if let Some((pos, why)) = best {
                self.goto(pos)?;
                return Ok(self.stopped(match why {
                    Some(b) => Why::Breakpoint(b),
                    None => Why::Step,
                }));
            }
            if from == 0 {
                self.goto(Pos::start(0))?;
                return Ok(self.stopped(Why::Start));
            }
            hi = Pos::start(from);
        }
    }

    fn stopped(&self, why: Why) -> Stopped {
        Stopped {
            why,
            pos: self.pos(),
            who: self.snap.running,
        }
    }
}

/// The trace records of tick `tick`, from the record.
fn records_of(rec: &Record, tick: u64) -> Vec<String> {
    rec.outs_of(tick).map(str::to_owned).collect()
}

/// The event records of tick `tick`, from the record.
fn events_of(rec: &Record, tick: u64) -> Vec<String> {
    rec.outs_of(tick)
        .filter(|l| l.contains("\"kind\":\"event\""))
        .map(str::to_owned)
        .collect()
}

/// The behaviour a line of `s`'s function joins, if it joins one: `s`'s
/// line and function.
fn joins_on_line(s: &Seen, m: &Module) -> Option<u32> {
    let f = m.funcs.get(s.stop.func as usize)?;
    f.code.iter().enumerate().find_map(|(pc, i)| {
        let on_line = f.line_at(pc) == Some(s.stop.line);
        match (on_line, crate::watch::mark_of(*i)) {
            (true, Some(Mark::Joins(b))) => Some(b),
            _ => None,
        }
    })
}

fn slot_of(m: &Module, who: Runner, b: u32) -> bool {
    matches!(who, Runner::Behaviour(slot) if m.instance_of(slot).is_some_and(|(d, _)| d == b))
}

/// Whether going forward from `here` by `mv` stops at `x` (a stop past it).
fn steps_to(mv: Move, here: Option<&Seen>, x: &Seen, m: &Module) -> bool {
    if !x.line_stop {
        return false;
    }
    let Some(h) = here else {
        // From a tick's start: the first line anywhere.
        return true;
    };
    let (hs, xs) = (&h.stop, &x.stop);
    let later_run = xs.pos.tick != hs.pos.tick || xs.run != hs.run;
    match mv {
        Move::StepIn => match joins_on_line(h, m) {
            Some(b) => {
                (xs.first && slot_of(m, xs.who, b))
                    || (xs.who == hs.who && xs.pos.tick != hs.pos.tick)
            }
            None => xs.who == hs.who,
        },
        Move::StepOver => xs.who == hs.who && xs.depth <= hs.depth,
        Move::StepOut => xs.who == hs.who && (xs.depth < hs.depth || (hs.depth == 1 && later_run)),
        Move::Continue | Move::Tick => false,
    }
}

/// Whether `x` (a stop before `here`) is one going back from `here` by
/// `mv` may stop at; the last such is where it stops.
fn steps_back_to(mv: Move, here: Option<&Seen>, x: &Seen, m: &Module) -> bool {
    let Some(h) = here else {
        return x.line_stop;
    };
    let (hs, xs) = (&h.stop, &x.stop);
    match mv {
        // Back out of a behaviour's first line: to the join that started
        // it, if that is later than its last line before.
        Move::StepIn => {
            (x.line_stop && xs.who == hs.who)
                || (matches!(hs.who, Runner::Behaviour(_))
                    && matches!(x.mark, Some(Mark::Joins(b)) if slot_of(m, hs.who, b)))
        }
        Move::StepOver => x.line_stop && xs.who == hs.who && xs.depth <= hs.depth,
        Move::StepOut => {
            let earlier_run = xs.pos.tick != hs.pos.tick || xs.run != hs.run;
            x.line_stop
                && xs.who == hs.who
                && (xs.depth < hs.depth || (hs.depth == 1 && earlier_run))
        }
        Move::Continue | Move::Tick => false,
    }
}
