//! The scheduler: the tick cycle of design brief §4.
//!
//! Each [`Vm::tick`]:
//! 1. latches the host's sensor values;
//! 2. collects occurrences: events emitted last tick (in emission order),
//!    host-injected events (in arrival order), due timers, then detectors
//!    whose inputs changed (all of them on the first tick), in declaration
//!    order;
//! 3. dispatches every armed handler whose event occurred, by rule level
//!    (high first), then occurrence order, then rule source order;
//! 4. arbitrates resources and `>>` preemption (only when something that
//!    affects them changed);
//! 5. runs the runnable behaviours by level, then join order, each for at
//!    most its slice, all within the tick's budget.
//!
//! Per-tick cost follows what happens in the tick: waiting threads sit in a
//! timer queue, runnable ones in an ordered ready set, and events find their
//! handlers through an index. `spec/semantics.md` (part 2) states every rule
//! with the test that pins it.

pub mod trace;

use crate::interp::{Clock, Op};
use crate::thread::{Outcome, Thread};
use crate::verify::Verified;
use crate::{HostError, Instance, Limits, LinkError, Linker};
use rpl_bytecode::module::EventSource;
use rpl_bytecode::{Module, Str, Type, Value};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet};
use trace::{Body, Reason, Record, RuleAction, Source, State};

/// Microseconds in a day.
const DAY_US: i64 = 86_400_000_000;

/// How a VM runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Config {
    /// Virtual time per tick, in microseconds (default 10 ms).
    pub period_us: i64,
    /// The clock at tick 0, in microseconds since midnight (default 00:00).
    pub start_us: i64,
    /// Most instructions a behaviour runs per tick before it is preempted.
    pub slice: u64,
    /// Most behaviour instructions per tick, all behaviours together.
    pub budget: u64,
    pub limits: Limits,
    /// Emit a `tick_stats` record at the end of every tick.
    pub tick_stats: bool,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            period_us: 10_000,
            start_us: 0,
            slice: 10_000,
            budget: 100_000,
            limits: Limits::default(),
            tick_stats: false,
        }
    }
}

/// An async call in flight.
pub type Ticket = u64;

/// What the host gives the VM for one tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TickInputs {
    /// New sensor values, by sensor index. Sensors not listed keep their
    /// value.
    pub sensors: Vec<(u32, Value)>,
    /// Injected events, by event index, in arrival order.
    pub events: Vec<(u32, Vec<Value>)>,
    /// Completed async calls.
    pub completions: Vec<(Ticket, Result<Value, String>)>,
}

impl TickInputs {
    pub fn clear(&mut self) {
        self.sensors.clear();
        self.events.clear();
        self.completions.clear();
    }
}

/// An async extern call the host must complete.
#[derive(Clone, Debug, PartialEq)]
pub struct AsyncCall {
    pub ticket: Ticket,
    pub ext: u32,
    pub args: Vec<Value>,
    pub behaviour: u32,
}

/// Counters of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickStats {
    /// Behaviour instructions (bounded by the budget).
    pub instructions: u64,
    /// Detector, handler and hook instructions (bounded statically).
    pub bounded_instructions: u64,
    pub budget_left: u64,
    pub threads_run: u32,
    /// Runnable behaviours that did not run because the budget ran out.
    pub skipped: u32,
}

/// What one tick did.
#[derive(Debug)]
pub struct TickReport<'a> {
    pub tick: u64,
    pub records: &'a [Record],
    /// Async calls started this tick, for the host to complete.
    pub async_calls: &'a [AsyncCall],
    /// Async calls cancelled this tick (their behaviour quit or faulted).
    pub cancelled: &'a [Ticket],
    pub stats: TickStats,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Block {
    Ready,
    /// `wait d`: sleeping until this tick.
    Sleep(u64),
    /// `wait until`: re-run every tick.
    Until,
    Async(Ticket),
}

struct Beh {
    live: bool,
    /// The state when not live: inactive, finished, quit or faulted.
    ended: State,
    /// The state last traced.
    shown: State,
    thread: Option<Thread>,
    level: u32,
    rule: u32,
    activation: u64,
    join_seq: u64,
    args: Vec<Value>,
    suspended: bool,
    preempted: bool,
    block: Block,
    /// Ticks of `wait` left, frozen while paused.
    frozen: Option<u64>,
    /// A completion that arrived while paused.
    parked: Option<Value>,
    /// In the ready set.
    queued: bool,
    /// Holds its resources.
    holds: bool,
    /// Preempted by a `>>` rule (rather than for a resource).
    by_rule: bool,
}

impl Beh {
    /// A behaviour that has never been joined.
    fn inactive() -> Beh {
        Beh {
            live: false,
            ended: State::Inactive,
            shown: State::Inactive,
            thread: None,
            level: 0,
            rule: 0,
            activation: 0,
            join_seq: 0,
            args: Vec::new(),
            suspended: false,
            preempted: false,
            block: Block::Ready,
            frozen: None,
            parked: None,
            queued: false,
            holds: false,
            by_rule: false,
        }
    }

    fn state(&self) -> State {
        if !self.live {
            self.ended
        } else if self.suspended {
            State::Suspended
        } else if self.preempted {
            State::Preempted
        } else if self.block == Block::Ready {
            State::Running
        } else {
            State::Waiting
        }
    }

    fn key(&self, b: u32) -> (Reverse<u32>, u64, u32) {
        (Reverse(self.level), self.join_seq, b)
    }
}

struct Activation {
    id: u64,
    /// Entered handlers, from the top handler (index 0) down.
    path: Vec<u32>,
    /// Live behaviours it joined.
    live: u32,
}

struct Occ {
    event: u32,
    args: Vec<Value>,
}

/// A program running on the scheduler.
pub struct Vm {
    inst: Instance,
    config: Config,
    tick: u64,
    behs: Vec<Beh>,
    acts: Vec<Option<Activation>>,
    next_activation: u64,
    next_join: u64,
    next_ticket: Ticket,
    /// Rules with a handler on each event, in source order.
    rules_by_event: Vec<Vec<u32>>,
    /// Children of each handler, per rule.
    children: Vec<Vec<Vec<u32>>>,
    /// Detector events reading each sensor.
    detectors_by_sensor: Vec<Vec<u32>>,
    ready: BTreeSet<(Reverse<u32>, u64, u32)>,
    sleepers: BTreeMap<(u64, u32), ()>,
    /// Async calls in flight: ticket to (behaviour, extern).
    pending: BTreeMap<Ticket, (u32, u32)>,
    auto_complete: Vec<(Ticket, Value)>,
    timers: BTreeMap<(u64, u32), i64>,
    holder: Vec<Option<u32>>,
    dirty: bool,
    /// Emitted this tick, dispatched next tick.
    emitted: Vec<(u32, Vec<Value>, Source)>,
    occs: Vec<Occ>,
    records: Vec<Record>,
    async_calls: Vec<AsyncCall>,
    cancelled: Vec<Ticket>,
    check_end: Vec<u32>,
    detector_mark: Vec<u64>,
    scratch_rules: Vec<(Reverse<u32>, usize, u32)>,
    scratch_ready: Vec<(Reverse<u32>, u64, u32)>,
    stats: TickStats,
    /// A hook is running: its calls are traced as the hook's.
    in_hook: bool,
    /// Live behaviours, so that arbitration never scans the dead ones.
    live_behs: BTreeSet<u32>,
    /// Live activations of rules that preempt others (`>>`).
    live_preemptors: BTreeSet<u32>,
    /// The thread detectors, handlers and hooks run on, reused.
    scratch_thread: Thread,
    /// Path buffers of ended activations, reused.
    spare_paths: Vec<Vec<u32>>,
    /// Buffers swapped in and out each tick, so that steady-state ticks
    /// allocate nothing.
    scratch_emitted: Vec<(u32, Vec<Value>, Source)>,
    scratch_effects: Vec<(u32, Vec<Value>)>,
    scratch_ops: Vec<Op>,
    scratch_detectors: Vec<u32>,
    scratch_checks: Vec<u32>,
    scratch_auto: Vec<(Ticket, Value)>,
}

impl Vm {
    /// Links `program` and prepares tick 0.
    ///
    /// # Errors
    /// An extern the linker lacks or has with another signature.
    pub fn new(program: Verified, linker: Linker, config: Config) -> Result<Vm, LinkError> {
        let threads = program.module().behaviours.len();
        if threads > config.limits.threads {
            return Err(LinkError::Limit {
                what: "behaviours (green threads)",
                count: threads,
                limit: config.limits.threads,
            });
        }
        let mut inst = Instance::new(program, linker, config.limits.clone())?;
        inst.host.record_calls = true;
        let m = inst.program().module().clone();
        let nb = m.behaviours.len();
        let behs = (0..nb).map(|_| Beh::inactive()).collect();
        let mut rules_by_event = vec![Vec::new(); m.events.len()];
        let mut children = Vec::with_capacity(m.rules.len());
        for (ri, r) in m.rules.iter().enumerate() {
            let mut kids = vec![Vec::new(); r.handlers.len()];
            for (hi, h) in r.handlers.iter().enumerate() {
                if let Some(p) = h.parent {
                    kids[p as usize].push(hi as u32);
                }
                let list: &mut Vec<u32> = &mut rules_by_event[h.event as usize];
                if list.last() != Some(&(ri as u32)) {
                    list.push(ri as u32);
                }
            }
            children.push(kids);
        }
        let mut detectors_by_sensor = vec![Vec::new(); m.sensors.len()];
        for (ei, e) in m.events.iter().enumerate() {
            if let EventSource::Detector { inputs, .. } = &e.source {
                for &s in inputs {
                    detectors_by_sensor[s as usize].push(ei as u32);
                }
            }
        }
        let mut vm = Vm {
            config,
            tick: 0,
            behs,
            acts: (0..m.rules.len()).map(|_| None).collect(),
            next_activation: 1,
            next_join: 1,
            next_ticket: 1,
            rules_by_event,
            children,
            detectors_by_sensor,
            ready: BTreeSet::new(),
            sleepers: BTreeMap::new(),
            pending: BTreeMap::new(),
            auto_complete: Vec::new(),
            timers: BTreeMap::new(),
            holder: vec![None; m.resources.len()],
            dirty: false,
            emitted: Vec::new(),
            occs: Vec::new(),
            records: Vec::new(),
            async_calls: Vec::new(),
            cancelled: Vec::new(),
            check_end: Vec::new(),
            detector_mark: vec![u64::MAX; m.events.len()],
            scratch_rules: Vec::new(),
            scratch_ready: Vec::new(),
            stats: TickStats::default(),
            in_hook: false,
            live_behs: BTreeSet::new(),
            live_preemptors: BTreeSet::new(),
            scratch_thread: Thread::empty(),
            spare_paths: Vec::new(),
            scratch_emitted: Vec::new(),
            scratch_effects: Vec::new(),
            scratch_ops: Vec::new(),
            scratch_detectors: Vec::new(),
            scratch_checks: Vec::new(),
            scratch_auto: Vec::new(),
            inst,
        };
        vm.config.period_us = vm.config.period_us.max(1);
        for (ei, e) in m.events.iter().enumerate() {
            match e.source {
                EventSource::Every { period_us } => {
                    let t = vm.tick_at(period_us);
                    vm.timers.insert((t, ei as u32), period_us);
                }
                EventSource::At { time_us } => {
                    let start = vm.config.start_us.rem_euclid(DAY_US);
                    let first = (time_us - start).rem_euclid(DAY_US);
                    let t = vm.tick_at(first);
                    vm.timers.insert((t, ei as u32), first);
                }
                _ => {}
            }
        }
        Ok(vm)
    }

    pub fn module(&self) -> &Module {
        self.inst.program().module()
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The number of the next tick to run.
    pub fn tick_number(&self) -> u64 {
        self.tick
    }

    /// The state of behaviour `b`.
    pub fn state(&self, b: u32) -> State {
        self.behs
            .get(b as usize)
            .map_or(State::Inactive, Beh::state)
    }

    /// The level behaviour `b` runs at (its joining rule's).
    pub fn level(&self, b: u32) -> u32 {
        self.behs.get(b as usize).map_or(0, |x| x.level)
    }

    /// The rule that joined behaviour `b`, while it is live.
    pub fn joined_by(&self, b: u32) -> Option<u32> {
        self.behs.get(b as usize).filter(|x| x.live).map(|x| x.rule)
    }

    /// The current value of global `g`.
    pub fn global(&self, g: u32) -> Option<&Value> {
        self.inst.globals.get(g as usize)
    }

    /// The behaviour currently holding resource `r`.
    pub fn holder(&self, r: u32) -> Option<u32> {
        self.holder.get(r as usize).copied().flatten()
    }

    /// Whether rule `r` has a live activation.
    pub fn rule_live(&self, r: u32) -> bool {
        self.acts.get(r as usize).is_some_and(Option::is_some)
    }

    /// Lines the program logged, oldest first, taken out.
    pub fn take_logs(&mut self) -> Vec<String> {
        std::mem::take(&mut self.inst.host.logs)
    }

    /// The first tick at or after virtual time `us`.
    fn tick_at(&self, us: i64) -> u64 {
        let p = self.config.period_us;
        (us.max(0) as u64).div_ceil(p as u64)
    }

    fn now_us(&self) -> i64 {
        (self.tick as i64).saturating_mul(self.config.period_us)
    }

    fn record(&mut self, body: Body) {
        let t_us = self.now_us();
        self.records.push(Record {
            tick: self.tick,
            t_us,
            ms_decimals: self.config.period_us % 1000 != 0,
            body,
        });
    }

    /// The current value of sensor `s`.
    pub fn sensor(&self, s: u32) -> Option<&Value> {
        self.inst.sensors.get(s as usize)
    }

    /// Checks the host's inputs before anything of them is applied, so
    /// that a bad tick changes nothing and loses nothing. `tick` runs this
    /// first; hosts may call it to sort good inputs from bad ones.
    ///
    /// # Errors
    /// The first input that does not fit the program.
    pub fn check_inputs(&self, inputs: &TickInputs) -> Result<(), HostError> {
        let m = self.module();
        for (s, v) in &inputs.sensors {
            let Some(def) = m.sensors.get(*s as usize) else {
                return Err(HostError::NoSuchSensor(*s));
            };
            if !v.fits(def.ty) {
                return Err(HostError::SensorType {
                    sensor: def.name.clone(),
                    ty: def.ty,
                });
            }
        }
        for (e, args) in &inputs.events {
            let Some(def) = m.events.get(*e as usize) else {
                return Err(HostError::NoSuchEvent(*e));
            };
            if args.len() != def.outputs.len()
                || !args.iter().zip(&def.outputs).all(|(a, o)| a.fits(o.1))
            {
                return Err(HostError::EventArguments {
                    event: def.name.clone(),
                });
            }
        }
        for (t, r) in &inputs.completions {
            let Some(&(_, ext)) = self.pending.get(t) else {
                // A ticket issued earlier but no longer pending (its
                // behaviour quit, or it was completed already) is late, not
                // wrong: its completion is ignored. A ticket never issued is
                // host misuse.
                if *t == 0 || *t >= self.next_ticket {
                    return Err(HostError::NoSuchTicket(*t));
                }
                continue;
            };
            if let Ok(v) = r {
                let ret = m.externs[ext as usize].ret;
                if ret != Type::Unit && !v.fits(ret) {
                    return Err(HostError::CompletionType {
                        ticket: *t,
                        ty: ret,
                    });
                }
            }
        }
        Ok(())
    }

    /// Runs one tick.
    ///
    /// # Errors
    /// Inputs that do not fit the program (an unknown sensor, a value of
    /// the wrong type, …). Nothing of a rejected tick is applied.
    pub fn tick(&mut self, inputs: &TickInputs) -> Result<TickReport<'_>, HostError> {
        self.check_inputs(inputs)?;
        self.records.clear();
        self.async_calls.clear();
        self.cancelled.clear();
        self.stats = TickStats {
            budget_left: self.config.budget,
            ..TickStats::default()
        };
        let now = self.now_us();
        let start = self.config.start_us;
        self.inst.clock = Clock {
            tick: self.tick,
            now_us: now,
            clock_us: (start + now).rem_euclid(DAY_US),
        };

        // 1. Latch sensors; note which detectors must run.
        let first = self.tick == 0;
        let mut run_detectors = std::mem::take(&mut self.scratch_detectors);
        run_detectors.clear();
        for (s, v) in &inputs.sensors {
            let slot = &mut self.inst.sensors[*s as usize];
            let changed = match (&*slot, v) {
                (Value::Float(a), Value::Float(b)) => a.to_bits() != b.to_bits(),
                (a, b) => a != b,
            };
            if changed {
                *slot = v.clone();
                for &e in &self.detectors_by_sensor[*s as usize] {
                    if self.detector_mark[e as usize] != self.tick {
                        self.detector_mark[e as usize] = self.tick;
                        run_detectors.push(e);
                    }
                }
            }
        }
        if first {
            let m = self.inst.program().module();
            run_detectors.clear();
            run_detectors.extend(
                (0..m.events.len() as u32).filter(|&e| {
                    matches!(m.events[e as usize].source, EventSource::Detector { .. })
                }),
            );
        }
        run_detectors.sort_unstable();

        // Async completions from the host and from the VM's own defaults.
        for (t, r) in &inputs.completions {
            self.complete(*t, r.clone());
        }
        let mut auto = std::mem::take(&mut self.scratch_auto);
        std::mem::swap(&mut auto, &mut self.auto_complete);
        for (t, v) in auto.drain(..) {
            self.complete(t, Ok(v));
        }
        self.scratch_auto = auto;

        // 2. Collect occurrences.
        self.occs.clear();
        let mut last = std::mem::take(&mut self.scratch_emitted);
        std::mem::swap(&mut last, &mut self.emitted);
        for (e, args, source) in last.drain(..) {
            self.occur(e, args, source);
        }
        self.scratch_emitted = last;
        for (e, args) in &inputs.events {
            self.occur(*e, args.clone(), Source::Host);
        }
        while let Some((&(t, e), &last)) = self.timers.iter().next() {
            if t > self.tick {
                break;
            }
            self.timers.remove(&(t, e));
            let step = match self.module().events[e as usize].source {
                EventSource::At { .. } => DAY_US,
                EventSource::Every { period_us } => period_us,
                _ => continue,
            };
            let next = last.saturating_add(step);
            let nt = self.tick_at(next).max(self.tick + 1);
            self.timers.insert((nt, e), next);
            self.occur(e, Vec::new(), Source::Timer);
        }
        for &e in &run_detectors {
            self.run_detector(e);
        }
        self.scratch_detectors = run_detectors;

        // 3. Dispatch.
        self.dispatch();

        // 4. Arbitrate.
        if self.dirty {
            self.arbitrate();
        }

        // 5. Execute.
        self.execute();

        // End of tick: activations with nothing live end.
        let mut checks = std::mem::take(&mut self.scratch_checks);
        std::mem::swap(&mut checks, &mut self.check_end);
        for r in checks.drain(..) {
            if self.acts[r as usize].as_ref().is_some_and(|a| a.live == 0) {
                if let Some(a) = self.acts[r as usize].take() {
                    self.spare_paths.push(a.path);
                }
                self.live_preemptors.remove(&r);
                let event = self.module().rules[r as usize].handlers[0].event;
                self.record(Body::Rule {
                    rule: r,
                    handler: 0,
                    event,
                    action: RuleAction::Ended,
                });
                if !self.module().rules[r as usize].preempts.is_empty() {
                    self.dirty = true;
                }
            }
        }
        self.scratch_checks = checks;
        // A preempting activation that just ended, or a resource freed this
        // tick, is settled now: at the end of a tick no resource is held
        // while a higher-level behaviour waits for it.
        if self.dirty {
            self.arbitrate();
        }
        if self.config.tick_stats {
            let s = self.stats;
            self.record(Body::TickStats {
                instructions: s.instructions,
                bounded_instructions: s.bounded_instructions,
                budget_left: s.budget_left,
                threads_run: s.threads_run,
                skipped: s.skipped,
            });
        }
        self.tick += 1;
        Ok(self.last_report())
    }

    /// The report of the last tick run.
    pub fn last_report(&self) -> TickReport<'_> {
        TickReport {
            tick: self.tick.saturating_sub(1),
            records: &self.records,
            async_calls: &self.async_calls,
            cancelled: &self.cancelled,
            stats: self.stats,
        }
    }

    fn occur(&mut self, event: u32, args: Vec<Value>, source: Source) {
        self.record(Body::Event {
            event,
            args: args.clone(),
            source,
        });
        self.occs.push(Occ { event, args });
    }

    // ------------------------------------------------------------ bounded code

    /// Runs a bounded function to completion; returns its result, or
    /// `None` after a fault (traced, with `@Fault` raised).
    fn run_bounded(
        &mut self,
        func: u32,
        args: &[Value],
        who: &dyn Fn(&Module) -> String,
        behaviour: Option<u32>,
    ) -> Option<Option<Value>> {
        let mut t = std::mem::replace(&mut self.scratch_thread, Thread::empty());
        if t.reset(self.inst.program(), func, args).is_err() {
            self.scratch_thread = t;
            return None;
        }
        self.inst.effects.clear();
        let mut fuel = u64::MAX;
        let out = self.inst.run(&mut t, &mut fuel);
        self.scratch_thread = t;
        self.stats.bounded_instructions += u64::MAX - fuel;
        self.drain_host(behaviour);
        self.take_emitted();
        match out {
            Outcome::Finished(v) => Some(v),
            Outcome::Faulted(f) => {
                let name = who(self.module());
                self.fault(name, f.to_string());
                None
            }
            _ => None,
        }
    }

    /// Moves what the code that just ran emitted to the next tick's queue.
    fn take_emitted(&mut self) {
        let mut buf = std::mem::take(&mut self.scratch_effects);
        std::mem::swap(&mut buf, &mut self.inst.effects.emitted);
        for (e, a) in buf.drain(..) {
            self.emitted.push((e, a, Source::Emit));
        }
        self.scratch_effects = buf;
    }

    fn fault(&mut self, who: String, message: String) {
        self.record(Body::Fault {
            who: who.clone(),
            message: message.clone(),
        });
        self.emitted.push((
            0,
            vec![
                Value::Str(Str::unmetered(who)),
                Value::Str(Str::unmetered(message)),
            ],
            Source::Runtime,
        ));
    }

    /// Traces the extern calls and log lines of the code that just ran.
    fn drain_host(&mut self, behaviour: Option<u32>) {
        if !self.inst.host.calls.is_empty() {
            let calls: Vec<(u32, Vec<Value>)> = self.inst.host.calls.drain(..).collect();
            for (ext, args) in calls {
                let hook = self.in_hook;
                self.record(Body::Call {
                    behaviour: behaviour.unwrap_or(u32::MAX),
                    ext,
                    args,
                    ticket: None,
                    hook,
                });
            }
        }
        if !self.inst.host.logs.is_empty() {
            let logs = std::mem::take(&mut self.inst.host.logs);
            for text in logs {
                self.record(Body::Log { behaviour, text });
            }
        }
    }

    fn run_detector(&mut self, e: u32) {
        let EventSource::Detector { func, .. } = self.module().events[e as usize].source else {
            return;
        };
        let who = move |m: &Module| format!("@{}", m.events[e as usize].name);
        if self.run_bounded(func, &[], &who, None).is_some() {
            if let Some((ev, args)) = self.inst.effects.fired.take() {
                self.occur(ev, args, Source::Detector);
            }
        }
    }

    fn run_hook(&mut self, b: u32, hook: Option<u32>) {
        let Some(func) = hook else { return };
        let args = self.behs[b as usize].args.clone();
        let who = move |m: &Module| m.behaviours[b as usize].name.clone();
        self.in_hook = true;
        self.run_bounded(func, &args, &who, Some(b));
        self.in_hook = false;
    }

    // ---------------------------------------------------------------- dispatch

    fn dispatch(&mut self) {
        let mut order = std::mem::take(&mut self.scratch_rules);
        order.clear();
        for (oi, occ) in self.occs.iter().enumerate() {
            for &r in &self.rules_by_event[occ.event as usize] {
                let level = self.inst.program().module().rules[r as usize].level;
                order.push((Reverse(level), oi, r));
            }
        }
        order.sort_unstable();
        for &(_, oi, r) in &order {
            let event = self.occs[oi].event;
            let args = self.occs[oi].args.clone();
            self.offer(r, event, &args);
        }
        self.scratch_rules = order;
    }

    /// Offers an occurrence of `event` to rule `r`.
    // Running a handler in a match guard would hide a side effect.
    #[allow(clippy::collapsible_match)]
    fn offer(&mut self, r: u32, event: u32, args: &[Value]) {
        let top_event = self.module().rules[r as usize].handlers[0].event;
        match &self.acts[r as usize] {
            None if event == top_event => {
                if self.run_handler(r, 0, args) == Some(true) {
                    let id = self.next_activation;
                    self.next_activation += 1;
                    let mut path = self.spare_paths.pop().unwrap_or_default();
                    path.clear();
                    path.push(0);
                    self.acts[r as usize] = Some(Activation { id, path, live: 0 });
                    if !self.module().rules[r as usize].preempts.is_empty() {
                        self.live_preemptors.insert(r);
                        self.dirty = true;
                    }
                    self.record(Body::Rule {
                        rule: r,
                        handler: 0,
                        event,
                        action: RuleAction::Activated,
                    });
                    self.check_end.push(r);
                    self.apply_ops(r);
                }
            }
            None => {}
            Some(_) if event == top_event => {
                self.record(Body::Rule {
                    rule: r,
                    handler: 0,
                    event,
                    action: RuleAction::IgnoredLive,
                });
            }
            Some(act) => {
                // The deepest armed handler for the event wins: children of
                // the entered handlers, from the bottom of the path up.
                let depths = act.path.len();
                for depth in (0..depths).rev() {
                    let Some(node) = self.acts[r as usize]
                        .as_ref()
                        .and_then(|a| a.path.get(depth).copied())
                    else {
                        break;
                    };
                    for ki in 0..self.children[r as usize][node as usize].len() {
                        let h = self.children[r as usize][node as usize][ki];
                        if self.module().rules[r as usize].handlers[h as usize].event != event {
                            continue;
                        }
                        if self.run_handler(r, h, args) == Some(true) {
                            if let Some(a) = self.acts[r as usize].as_mut() {
                                a.path.truncate(depth + 1);
                                a.path.push(h);
                            }
                            self.record(Body::Rule {
                                rule: r,
                                handler: h,
                                event,
                                action: RuleAction::Entered,
                            });
                            self.apply_ops(r);
                            return;
                        }
                    }
                }
            }
        }
    }

    /// Runs handler `h` of rule `r`; `Some(passed)` unless it faulted.
    fn run_handler(&mut self, r: u32, h: u32, args: &[Value]) -> Option<bool> {
        let m = self.module();
        let hd = &m.rules[r as usize].handlers[h as usize];
        let (func, event) = (hd.func, hd.event);
        let n = m.funcs[func as usize].params.len();
        let who = move |m: &Module| format!("#{r} @{}", m.events[event as usize].name);
        match self.run_bounded(func, &args[..n.min(args.len())], &who, None) {
            Some(Some(Value::Int(1))) => Some(true),
            Some(_) => {
                self.record(Body::Rule {
                    rule: r,
                    handler: h,
                    event,
                    action: RuleAction::GuardFailed,
                });
                Some(false)
            }
            None => {
                self.inst.effects.ops.clear();
                self.record(Body::Rule {
                    rule: r,
                    handler: h,
                    event,
                    action: RuleAction::Faulted,
                });
                None
            }
        }
    }

    fn apply_ops(&mut self, r: u32) {
        let mut ops = std::mem::take(&mut self.scratch_ops);
        std::mem::swap(&mut ops, &mut self.inst.effects.ops);
        for op in ops.drain(..) {
            match op {
                Op::Join(b, args) => self.join(r, b, args),
                Op::Suspend(b) => self.suspend(r, b),
                Op::Resume(b) => self.resume(r, b),
                Op::Quit(b) => {
                    let applied = self.behs[b as usize].live;
                    self.record(Body::Op {
                        op: "quit",
                        behaviour: b,
                        rule: r,
                        applied,
                    });
                    if applied {
                        let hook = self.module().behaviours[b as usize].hooks.on_quit;
                        self.run_hook(b, hook);
                        self.end(b, State::Quit, Reason::Quit { rule: r });
                    }
                }
            }
        }
        self.scratch_ops = ops;
    }

    fn join(&mut self, r: u32, b: u32, args: Vec<Value>) {
        if self.behs[b as usize].live {
            self.record(Body::Op {
                op: "join",
                behaviour: b,
                rule: r,
                applied: false,
            });
            return;
        }
        self.record(Body::Op {
            op: "join",
            behaviour: b,
            rule: r,
            applied: true,
        });
        let m = self.inst.program().module();
        let body = m.behaviours[b as usize].body;
        let level = m.rules[r as usize].level;
        let Ok(thread) = Thread::new(self.inst.program(), body, &args) else {
            return;
        };
        let act = self.acts[r as usize].as_mut().map_or(0, |a| {
            a.live += 1;
            a.id
        });
        let seq = self.next_join;
        self.next_join += 1;
        let beh = &mut self.behs[b as usize];
        *beh = Beh {
            live: true,
            shown: beh.shown,
            thread: Some(thread),
            level,
            rule: r,
            activation: act,
            join_seq: seq,
            args,
            ..Beh::inactive()
        };
        self.live_behs.insert(b);
        self.requeue(b);
        self.dirty = true;
        self.show(b, Reason::Join { rule: r });
    }

    fn suspend(&mut self, r: u32, b: u32) {
        let beh = &self.behs[b as usize];
        let applied = beh.live && !beh.suspended;
        let was_active = !beh.preempted;
        self.record(Body::Op {
            op: "suspend",
            behaviour: b,
            rule: r,
            applied,
        });
        if !applied {
            return;
        }
        if was_active {
            let hook = self.module().behaviours[b as usize].hooks.on_suspend;
            self.run_hook(b, hook);
            self.pause(b);
        }
        self.behs[b as usize].suspended = true;
        self.release(b);
        self.requeue(b);
        self.show(b, Reason::Suspend { rule: r });
    }

    fn resume(&mut self, r: u32, b: u32) {
        let beh = &self.behs[b as usize];
        let applied = beh.live && beh.suspended;
        self.record(Body::Op {
            op: "resume",
            behaviour: b,
            rule: r,
            applied,
        });
        if !applied {
            return;
        }
        self.behs[b as usize].suspended = false;
        self.dirty = true;
        // If nothing stands in its way it continues at once; otherwise it
        // is preempted until arbitration grants what it needs, and `on
        // resume` runs when it continues.
        let rule = self.behs[b as usize].rule;
        let m = self.inst.program().module();
        let blocked_by_rule = self
            .live_preemptors
            .iter()
            .any(|&p| m.rules[p as usize].preempts.contains(&rule));
        let free = m.behaviours[b as usize]
            .uses
            .iter()
            .all(|&x| self.holder[x as usize].is_none());
        if !blocked_by_rule && free {
            let hook = m.behaviours[b as usize].hooks.on_resume;
            self.unpause(b);
            self.requeue(b);
            self.show(b, Reason::Resume { rule: r });
            self.run_hook(b, hook);
        } else {
            // Its end is reported as the cause's: `preemption ended` for a
            // `>>` rule, `resources back` for a resource.
            self.behs[b as usize].preempted = true;
            self.behs[b as usize].by_rule = blocked_by_rule;
            self.show(b, Reason::Resume { rule: r });
        }
    }

    /// Ends a live behaviour.
    fn end(&mut self, b: u32, state: State, reason: Reason) {
        let beh = &mut self.behs[b as usize];
        if !beh.live {
            return;
        }
        beh.live = false;
        beh.ended = state;
        self.live_behs.remove(&b);
        let beh = &mut self.behs[b as usize];
        beh.thread = None;
        beh.parked = None;
        beh.frozen = None;
        let block = beh.block;
        beh.block = Block::Ready;
        let (rule, act) = (beh.rule, beh.activation);
        if let Block::Sleep(t) = block {
            self.sleepers.remove(&(t, b));
        }
        if let Block::Async(ticket) = block {
            self.pending.remove(&ticket);
            self.auto_complete.retain(|(t, _)| *t != ticket);
            self.cancelled.push(ticket);
        }
        self.requeue(b);
        self.release(b);
        if let Some(a) = self.acts[rule as usize].as_mut() {
            if a.id == act {
                a.live = a.live.saturating_sub(1);
                if a.live == 0 {
                    self.check_end.push(rule);
                }
            }
        }
        self.show(b, reason);
    }

    /// Traces a state change, if there is one.
    fn show(&mut self, b: u32, reason: Reason) {
        let beh = &mut self.behs[b as usize];
        let now = beh.state();
        if now != beh.shown {
            let from = beh.shown;
            beh.shown = now;
            self.record(Body::State {
                behaviour: b,
                from,
                to: now,
                reason,
            });
        }
    }

    /// Puts a behaviour in or out of the ready set, by its state.
    fn requeue(&mut self, b: u32) {
        let beh = &mut self.behs[b as usize];
        let want = beh.live
            && !beh.suspended
            && !beh.preempted
            && matches!(beh.block, Block::Ready | Block::Until);
        let key = beh.key(b);
        if want && !beh.queued {
            beh.queued = true;
            self.ready.insert(key);
        } else if !want && beh.queued {
            beh.queued = false;
            self.ready.remove(&key);
        }
    }

    /// Stops the clock of a behaviour's `wait` while it is paused.
    fn pause(&mut self, b: u32) {
        let tick = self.tick;
        let beh = &mut self.behs[b as usize];
        if let Block::Sleep(t) = beh.block {
            self.sleepers.remove(&(t, b));
            beh.frozen = Some(t.saturating_sub(tick));
        }
    }

    /// Restarts the clock of a paused `wait`, and delivers a completion
    /// that arrived meanwhile.
    fn unpause(&mut self, b: u32) {
        let tick = self.tick;
        let beh = &mut self.behs[b as usize];
        if let (Block::Sleep(_), Some(left)) = (beh.block, beh.frozen.take()) {
            let t = tick + left;
            beh.block = Block::Sleep(t);
            self.sleepers.insert((t, b), ());
        }
        if let Some(v) = beh.parked.take() {
            if let Some(t) = beh.thread.as_mut() {
                t.complete_async(v);
            }
            beh.block = Block::Ready;
        }
    }

    fn release(&mut self, b: u32) {
        let beh = &mut self.behs[b as usize];
        if beh.holds {
            beh.holds = false;
            for h in self.holder.iter_mut() {
                if *h == Some(b) {
                    *h = None;
                }
            }
            self.dirty = true;
        }
    }

    fn complete(&mut self, ticket: Ticket, result: Result<Value, String>) {
        let Some((b, _)) = self.pending.remove(&ticket) else {
            return;
        };
        match result {
            Ok(v) => {
                let beh = &mut self.behs[b as usize];
                if beh.suspended || beh.preempted {
                    beh.parked = Some(v);
                } else {
                    if let Some(t) = beh.thread.as_mut() {
                        t.complete_async(v);
                    }
                    beh.block = Block::Ready;
                    self.requeue(b);
                    self.show(b, Reason::Completed);
                }
            }
            Err(message) => {
                let name = self.module().behaviours[b as usize].name.clone();
                self.end(b, State::Faulted, Reason::Fault);
                self.fault(name, format!("async extern failed: {message}"));
            }
        }
    }

    // --------------------------------------------------------------- arbitrate

    /// Grants resources and applies `>>` preemption. Each live, not
    /// suspended behaviour, by level (high first), then holding before not
    /// holding, then join order, takes all its resources if they are all
    /// free; one that cannot, or whose rule a live `>>` rule preempts, is
    /// preempted.
    fn arbitrate(&mut self) {
        self.dirty = false;
        let program = self.inst.program().clone();
        let m = program.module();
        let mut preempted_by: BTreeMap<u32, u32> = BTreeMap::new();
        for &r in &self.live_preemptors {
            for &p in &m.rules[r as usize].preempts {
                preempted_by.entry(p).or_insert(r);
            }
        }
        let mut order: Vec<(Reverse<u32>, bool, u64, u32)> = self
            .live_behs
            .iter()
            .map(|&i| (i, &self.behs[i as usize]))
            .filter(|(_, b)| !b.suspended)
            .map(|(i, b)| (Reverse(b.level), !b.holds, b.join_seq, i))
            .collect();
        order.sort_unstable();
        let mut taken = vec![None; self.holder.len()];
        let mut decisions = Vec::with_capacity(order.len());
        for &(_, _, _, b) in &order {
            let beh = &self.behs[b as usize];
            if let Some(&by) = preempted_by.get(&beh.rule) {
                decisions.push((b, Some(Reason::PreemptedBy { rule: by })));
                continue;
            }
            let uses = &m.behaviours[b as usize].uses;
            match uses.iter().find(|&&r| taken[r as usize].is_some()) {
                Some(&r) => decisions.push((b, Some(Reason::Resource { resource: r }))),
                None => {
                    for &r in uses {
                        taken[r as usize] = Some(b);
                    }
                    decisions.push((b, None));
                }
            }
        }
        self.holder = taken;
        for (b, lost) in decisions {
            let holds = !m.behaviours[b as usize].uses.is_empty() && lost.is_none();
            self.behs[b as usize].holds = holds;
            let was_preempted = self.behs[b as usize].preempted;
            match lost {
                Some(reason) if !was_preempted => {
                    self.run_hook(b, m.behaviours[b as usize].hooks.on_suspend);
                    self.pause(b);
                    self.behs[b as usize].preempted = true;
                    self.behs[b as usize].by_rule = matches!(reason, Reason::PreemptedBy { .. });
                    self.requeue(b);
                    self.show(b, reason);
                }
                None if was_preempted => {
                    self.behs[b as usize].preempted = false;
                    self.unpause(b);
                    self.requeue(b);
                    let reason = if std::mem::take(&mut self.behs[b as usize].by_rule) {
                        Reason::PreemptionEnded
                    } else {
                        Reason::ResourceBack
                    };
                    self.show(b, reason);
                    self.run_hook(b, m.behaviours[b as usize].hooks.on_resume);
                }
                _ => {}
            }
        }
    }

    // ----------------------------------------------------------------- execute

    fn execute(&mut self) {
        // Wake the sleepers that are due.
        while let Some((&(t, b), _)) = self.sleepers.iter().next() {
            if t > self.tick {
                break;
            }
            self.sleepers.remove(&(t, b));
            self.behs[b as usize].block = Block::Ready;
            self.requeue(b);
            self.show(b, Reason::Woke);
        }
        let mut ready = std::mem::take(&mut self.scratch_ready);
        ready.clear();
        ready.extend(self.ready.iter().copied());
        for &(_, _, b) in &ready {
            if !self.behs[b as usize].queued {
                continue;
            }
            let left = self.stats.budget_left;
            if left == 0 {
                self.stats.skipped += 1;
                continue;
            }
            let fuel0 = self.config.slice.min(left);
            let mut fuel = fuel0;
            let Some(mut thread) = self.behs[b as usize].thread.take() else {
                continue;
            };
            let was_until = self.behs[b as usize].block == Block::Until;
            if was_until {
                self.behs[b as usize].block = Block::Ready;
            }
            self.inst.effects.clear();
            let out = self.inst.run(&mut thread, &mut fuel);
            self.behs[b as usize].thread = Some(thread);
            let used = fuel0 - fuel;
            self.stats.instructions += used;
            self.stats.budget_left -= used;
            self.stats.threads_run += 1;
            if was_until && out != Outcome::WaitTick {
                // The condition held: it was running when it made its calls.
                self.show(b, Reason::Woke);
            }
            self.drain_host(Some(b));
            self.take_emitted();
            match out {
                Outcome::Finished(_) => self.end(b, State::Finished, Reason::Finished),
                Outcome::Wait(us) => {
                    let ticks = if us <= 0 {
                        1
                    } else {
                        (us as u64).div_ceil(self.config.period_us as u64).max(1)
                    };
                    let t = self.tick + ticks;
                    self.behs[b as usize].block = Block::Sleep(t);
                    self.sleepers.insert((t, b), ());
                    self.requeue(b);
                    self.show(b, Reason::Wait);
                }
                Outcome::WaitTick => {
                    self.behs[b as usize].block = Block::Until;
                    self.show(b, Reason::WaitUntil);
                }
                Outcome::Async { ext, args } => {
                    let ticket = self.next_ticket;
                    self.next_ticket += 1;
                    self.record(Body::Call {
                        behaviour: b,
                        ext,
                        args: args.clone(),
                        ticket: Some(ticket),
                        hook: false,
                    });
                    self.pending.insert(ticket, (b, ext));
                    self.behs[b as usize].block = Block::Async(ticket);
                    self.requeue(b);
                    if self.inst.host.provides_async(ext) {
                        self.async_calls.push(AsyncCall {
                            ticket,
                            ext,
                            args,
                            behaviour: b,
                        });
                    } else {
                        let ret = self.module().externs[ext as usize].ret;
                        self.auto_complete.push((ticket, Value::zero(ret)));
                    }
                    self.show(b, Reason::Async);
                }
                Outcome::OutOfFuel => {}
                Outcome::Faulted(f) => {
                    let name = self.module().behaviours[b as usize].name.clone();
                    self.end(b, State::Faulted, Reason::Fault);
                    self.fault(name, f.to_string());
                }
            }
        }
        self.scratch_ready = ready;
    }
}
