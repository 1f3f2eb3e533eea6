//! The scheduler: the tick cycle of spec/semantics.md part 2.
//!
//! Each [`Vm::tick`]:
//! 1. latches the host's sensor values;
//! 2. collects occurrences: events emitted last tick (in emission order),
//!    host-injected events (in arrival order), due timers, then detectors
//!    whose inputs changed (all of them on the first tick), in declaration
//!    order;
//! 3. dispatches every rule that handles each occurrence, by rule level
//!    (high first), then occurrence order, then rule source order;
//! 4. arbitrates resources and `>>` preemption (only when something that
//!    affects them changed);
//! 5. runs the runnable behaviours by level, then join order, each for at
//!    most its slice, all within the tick's budget.
//!
//! The state is split by what owns it: behaviours and their lifecycle
//! (`behaviour.rs`), activations (`activation.rs`), the ready and sleeper
//! queues (`queues.rs`), event timers (`timers.rs`), async calls in flight
//! (`pending.rs`), occurrences (`events.rs`), and arbitration as a pure
//! function (`arbitrate.rs`). The phases are `dispatch.rs`, `lifecycle.rs`
//! (behaviour operations and holds) and `execute.rs`; `invariants.rs`
//! checks what must hold between ticks.
#[allow(unused_imports)]
use crate::prelude::*;

mod activation;
mod arbitrate;
mod behaviour;
mod contention;
mod dispatch;
mod events;
mod execute;
mod fork;
mod held;
pub mod ids;
mod index;
mod invariants;
mod lifecycle;
mod pending;
mod queues;
mod sleepers;
mod timers;
pub mod trace;
mod writes;

pub use execute::LONG_SLICE_STREAK;

use crate::interp::Clock;
use crate::verify::Verified;
use crate::{HostError, Instance, Limits, LinkError, Linker};
use activation::Activations;
use behaviour::Beh;
use contention::{Contention, Running};
use events::Events;
use ids::{ActId, BehId, EventId, RuleId};
use index::Index;
use pending::Pending;
use queues::{Queues, ReadyKey};
use rpl_bytecode::ids::{ExternId, GlobalId, ResourceId, SensorId};
use rpl_bytecode::{Module, Type, Value};
use timers::{Timers, DAY_US};
use trace::{Body, Record, State};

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
    /// Most detector, handler and hook instructions per tick, all together.
    /// Their static bounds make each run finite; this makes the tick's
    /// total finite too. Code that runs past it faults.
    pub bounded_budget: u64,
    /// What the VM may use (memory, call depth, events and log per tick).
    pub limits: Limits,
    /// Emit a `tick_stats` record at the end of every tick.
    pub tick_stats: bool,
    /// The seed of `random()` (default 0). It is in every record, so a
    /// replay draws the same numbers.
    pub seed: u64,
    /// Which trace records a tick builds (default: all of them).
    pub trace: Trace,
}

/// The records buffer an idle VM keeps: room for a busy tick's records.
const KEPT_RECORDS: usize = 256;

/// Ticks in a row a records buffer must have been four times larger than
/// it needed before half of it goes back: a burst (a join of 10,000
/// behaviours kept 2.6 MB for good) is given back, a buffer that a
/// periodic burst refills is not (a steady run allocates nothing).
const SLACK_TICKS: u32 = 1_000;

/// How long the records buffer has been oversized, and the most it held
/// meanwhile.
#[derive(Clone, Default)]
struct Slack {
    ticks: u32,
    high: usize,
}

impl Slack {
    /// Empties `v` for the next tick; gives back half its memory when it
    /// has been oversized for [`SLACK_TICKS`] ticks.
    #[inline]
    fn recycle<T>(&mut self, v: &mut Vec<T>) {
        let len = v.len();
        v.clear();
        if v.capacity() > KEPT_RECORDS {
            self.oversized(v, len);
        }
    }

    #[cold]
    #[inline(never)]
    fn oversized<T>(&mut self, v: &mut Vec<T>, len: usize) {
        let cap = v.capacity();
        if len >= cap / 4 {
            *self = Slack::default();
            return;
        }
        self.high = self.high.max(len);
        self.ticks += 1;
        if self.ticks >= SLACK_TICKS {
            v.shrink_to((2 * self.high).max(KEPT_RECORDS).max(cap / 2));
            *self = Slack::default();
        }
    }
}

/// Which trace records a tick builds ([`Config::trace`]). A record costs
/// its building even when no one reads it; a host that reads only what
/// went wrong says so, and the VM builds only the records that report a
/// fault, a loss or the program's own output ([`Body::essential`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Trace {
    /// Every record: what `rpl run`, `rpl test`, records and replays read.
    #[default]
    Full,
    /// Only the essential records: faults, `log` lines, budget records,
    /// `tick_stats`, and a rule's `ignored_live`, `not_armed` and
    /// `faulted`. Nothing dropped or failed goes unrecorded; changes of
    /// state, calls, emits, dispatches and operations are not traced.
    Essential,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            period_us: 10_000,
            start_us: 0,
            slice: 10_000,
            budget: 100_000,
            bounded_budget: rpl_bytecode::bound::DEFAULT_BOUNDED_BUDGET,
            limits: Limits::default(),
            tick_stats: false,
            seed: 0,
            trace: Trace::Full,
        }
    }
}

impl Config {
    /// The names of the limits [`Config::set_limit`] sets: a scenario's
    /// `[limits]` keys, `rpl run`'s flags, the C and Python APIs' names.
    pub const LIMIT_KEYS: [&'static str; 8] = [
        "threads",
        "budget",
        "slice",
        "string_bytes",
        "queued_events",
        "bounded_budget",
        "log_bytes",
        "memory_bytes",
    ];

    /// Sets the limit named `key` (one of [`Config::LIMIT_KEYS`]) to `n`;
    /// false, and nothing set, for a key that names none. A value out of
    /// range is [`Config::check`]'s to refuse.
    pub fn set_limit(&mut self, key: &str, n: u64) -> bool {
        let size = usize::try_from(n).unwrap_or(usize::MAX);
        match key {
            "threads" => self.limits.threads = size,
            "budget" => self.budget = n,
            "slice" => self.slice = n,
            "string_bytes" => self.limits.string_bytes = size,
            "queued_events" => self.limits.queued_events = size,
            "bounded_budget" => self.bounded_budget = n,
            "log_bytes" => self.limits.log_bytes = size,
            "memory_bytes" => self.limits.memory_bytes = size,
            _ => return false,
        }
        true
    }

    /// Whether every field is in range: a period of at least 1 µs, a start
    /// within the day, fuel from 1 to [`crate::limits::MAX_FUEL`], and the
    /// limits ([`Limits::check`]).
    ///
    /// # Errors
    /// The first field out of range, by name.
    pub fn check(&self) -> Result<(), String> {
        if self.period_us < 1 {
            return Err(format!(
                "`period_us` must be at least 1, not {}",
                self.period_us
            ));
        }
        if !(0..DAY_US).contains(&self.start_us) {
            return Err(format!(
                "`start_us` must be a time of day (0 to 24 h), not {}",
                self.start_us
            ));
        }
        let max = crate::limits::MAX_FUEL;
        for (name, v) in [
            ("slice", self.slice),
            ("budget", self.budget),
            ("bounded_budget", self.bounded_budget),
        ] {
            if !(1..=max).contains(&v) {
                return Err(format!("`{name}` must be from 1 to {max}, not {v}"));
            }
        }
        self.limits.check()
    }
}

/// An async call in flight.
pub type Ticket = u64;

/// One input from the host, as a queue carries it to a running VM
/// (`rpl::runtime`, the bridge) before a tick gathers it into
/// [`TickInputs`].
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// A new value for a sensor, from the next tick on.
    Sensor(SensorId, Value),
    /// An occurrence of an event with its values, injected in the next tick.
    Event(EventId, Vec<Value>),
    /// The completion of an async call: its result, or a failure message.
    Complete(Ticket, Result<Value, String>),
}

/// What the host gives the VM for one tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TickInputs {
    /// New sensor values. Sensors not listed keep their value.
    pub sensors: Vec<(SensorId, Value)>,
    /// Injected events, in arrival order.
    pub events: Vec<(EventId, Vec<Value>)>,
    /// Completed async calls.
    pub completions: Vec<(Ticket, Result<Value, String>)>,
}

impl TickInputs {
    /// Sets sensor `s` to `v` this tick.
    pub fn set<T: crate::HostType>(&mut self, s: crate::Sensor<T>, v: T) -> &mut TickInputs {
        self.sensors.push((s.id, v.into_value()));
        self
    }

    /// Injects event `e` with `args` this tick (checked against the
    /// event's values when the tick runs).
    pub fn emit(&mut self, e: crate::Event, args: Vec<Value>) -> &mut TickInputs {
        self.events.push((e.id, args));
        self
    }

    /// Adds one queued input.
    pub fn push(&mut self, i: Input) -> &mut TickInputs {
        match i {
            Input::Sensor(s, v) => self.sensors.push((s, v)),
            Input::Event(e, a) => self.events.push((e, a)),
            Input::Complete(t, r) => self.completions.push((t, r)),
        }
        self
    }

    /// Completes async call `t` with `result`.
    pub fn complete(&mut self, t: Ticket, result: Result<Value, String>) -> &mut TickInputs {
        self.completions.push((t, result));
        self
    }

    /// Whether it holds nothing for the VM.
    pub fn is_empty(&self) -> bool {
        self.sensors.is_empty() && self.events.is_empty() && self.completions.is_empty()
    }

    /// Empties it for the next tick, keeping its buffers.
    pub fn clear(&mut self) {
        self.sensors.clear();
        self.events.clear();
        self.completions.clear();
    }
}

/// An async extern call the host must complete.
#[derive(Clone, Debug, PartialEq)]
pub struct AsyncCall {
    /// What to complete it with (`TickInputs::complete`).
    pub ticket: Ticket,
    /// The extern.
    pub ext: ExternId,
    /// Its arguments.
    pub args: Vec<Value>,
    /// The behaviour that waits for it.
    pub behaviour: BehId,
}

/// Counters of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickStats {
    /// Behaviour instructions (bounded by the budget).
    pub instructions: u64,
    /// Detector, handler and hook instructions (bounded statically).
    pub bounded_instructions: u64,
    /// Behaviour instructions left of the tick's budget.
    pub budget_left: u64,
    /// Behaviour threads that ran.
    pub threads_run: u32,
    /// Runnable behaviours that did not run because the budget ran out.
    pub skipped: u32,
}

/// What one tick did.
#[derive(Debug)]
pub struct TickReport<'a> {
    /// The tick that ran.
    pub tick: u64,
    /// Its trace records, in order.
    pub records: &'a [Record],
    /// Async calls started this tick, for the host to complete.
    pub async_calls: &'a [AsyncCall],
    /// Async calls cancelled this tick (their behaviour quit or faulted,
    /// or their `within` deadline passed): the host abandons the action.
    pub cancelled: &'a [Ticket],
    /// Async calls whose behaviour was suspended or preempted this tick:
    /// the host should pause the action (stop the wheels).
    pub paused: &'a [Ticket],
    /// Paused async calls whose behaviour continues this tick: the host
    /// should carry on with the action.
    pub resumed: &'a [Ticket],
    /// What it counted.
    pub stats: TickStats,
}

/// What the run has counted so far, for its summary: occurrences a live
/// activation ignored, and behaviours the budget starved or that ran long.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Occurrences of each rule's own event ignored because its activation
    /// was live.
    pub ignored: Vec<u64>,
    /// Of those, timer occurrences: the activation of a periodic rule
    /// outlived its period.
    pub overran: Vec<u64>,
    /// Ticks on which the budget skipped each behaviour.
    pub skipped: Vec<u64>,
    /// The longest run of consecutive ticks on which each behaviour spent
    /// its whole slice.
    pub longest_slice_streak: Vec<u64>,
    /// Joins of each instanced behaviour refused because every instance
    /// was live, by behaviour (not slot).
    pub refused: Vec<u64>,
    /// Occurrences of each rule's own event held for later (`queue(n)`,
    /// `latest`) because every activation it may have was live.
    pub queued: Vec<u64>,
}

/// What [`Vm::memory`] reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Memory {
    /// Bytes of live strings the program made.
    pub string_bytes: usize,
    /// Register slots over all live behaviours' threads.
    pub registers: usize,
    /// What the meter holds: strings, and every thread's registers
    /// (handlers' and detectors' too) at `REGISTER_BYTES` a slot.
    pub charged_bytes: usize,
    /// The limit on `charged_bytes` (`Limits::memory_bytes`).
    pub limit_bytes: usize,
}

/// What a tick writes for the host: records and the calls to act on.
#[derive(Clone, Default)]
struct Output {
    records: Vec<Record>,
    async_calls: Vec<AsyncCall>,
    cancelled: Vec<Ticket>,
    paused: Vec<Ticket>,
    resumed: Vec<Ticket>,
    stats: TickStats,
    /// It holds an idle tick's output already (nothing, the whole budget
    /// left), so a run of idle ticks clears nothing.
    idle: bool,
    /// How long `records` has been oversized.
    slack: Slack,
}

/// Who an emitted event comes from, to know which activations it holds
/// open until it is dispatched.
#[derive(Clone)]
enum Origin {
    Nobody,
    Act(ActId),
    Beh(BehId),
    /// A behaviour that has just ended: its owners.
    Acts(Vec<ActId>),
}

/// Buffers swapped in and out each tick, so that steady-state ticks
/// allocate nothing.
#[derive(Clone, Default)]
struct Scratch {
    /// Faults of async calls the host failed, delivered with this tick's
    /// completions: raised after the tick's occurrences are collected, so
    /// that their `@Fault` is next tick's, as a sync failure's is (§2.7).
    late_faults: Vec<(String, String, Origin)>,
    /// Slots of the activations a settle ended.
    ended: Vec<u16>,
    pairs: Vec<(core::cmp::Reverse<u32>, usize, RuleId)>,
    ready: Vec<ReadyKey>,
    ops: Vec<crate::interp::Op>,
    effects: Vec<(u32, Vec<Value>)>,
    detectors: Vec<EventId>,
    auto: Vec<(Ticket, Value)>,
    checks: Vec<RuleId>,
    /// The thread detectors, handlers and hooks run on, reused.
    thread: Option<crate::Thread>,
    claims: Vec<arbitrate::Claim>,
    decisions: Vec<(BehId, Option<behaviour::Preempt>)>,
    /// Threads and owner lists of ended behaviours, for the next join (at
    /// most one per behaviour).
    threads: Vec<crate::Thread>,
    owners: Vec<Vec<ActId>>,
}

/// A program running on the scheduler.
pub struct Vm {
    inst: Instance,
    config: Config,
    tick: u64,
    index: Index,
    behs: Vec<Beh>,
    /// Arbitration's own state.
    arb: Contention,
    /// `next_due_tick()` as of the end of the last tick that ran its
    /// phases: only they change what is due (the host's calls between
    /// ticks do not), so an idle tick reads it instead of working it out.
    due: u64,
    next_join: u64,
    acts: Activations,
    /// Occurrences held for rules that had no room (`queue(n)`, `latest`).
    held: held::Held,
    /// Rules whose activation may have nothing left holding it.
    check_end: Vec<RuleId>,
    queues: Queues,
    timers: Timers,
    pending: Pending,
    events: Events,
    detector_mark: Vec<u64>,
    /// Per sensor, the behaviours whose `wait until` is parked on it
    /// (`Block::UntilSensor`): each at most once, so at most all of them.
    sensor_waiters: Vec<Vec<BehId>>,
    /// Per sensor, one past the last tick an input changed it (0: never).
    sensor_changed: Vec<u64>,
    /// The bounded code running outside a behaviour, if any.
    running: Running,
    out: Output,
    counters: Counters,
    warnings: Vec<String>,
    scratch: Scratch,
    /// Sensor writes made with `Vm::write` since the last tick, applied
    /// by the next one before its own inputs.
    staged: TickInputs,
    /// Check the invariants after every tick (debug builds, so every test).
    checking: bool,
}

impl Vm {
    /// Links `program` and prepares tick 0.
    ///
    /// # Errors
    /// An extern the linker lacks or has with another signature.
    pub fn new(program: Verified, linker: Linker, mut config: Config) -> Result<Vm, LinkError> {
        config.check().map_err(|why| LinkError::Config { why })?;
        // One thread per behaviour slot: an instanced behaviour has its
        // bound of them.
        let threads = program.module().behaviour_slots();
        if threads > config.limits.threads {
            return Err(LinkError::Limit {
                what: "behaviours (green threads)",
                count: threads,
                limit: config.limits.threads,
            });
        }
        config.period_us = config.period_us.max(1);
        let mut inst = Instance::new(program, linker, config.limits.clone())?;
        inst.seed(config.seed);
        inst.host.record_calls = config.trace == Trace::Full;
        inst.host.record_logs = true;
        let m = inst.program().module().clone();
        let (timers, mut warnings) = Timers::new(&m, config.period_us, config.start_us);
        for f in &m.funcs {
            if f.kind.is_bounded() && u64::from(f.bound) > config.bounded_budget {
                warnings.push(format!(
                    "`{}` may run {} instructions, over the bounded-code budget of {} per tick: if it does, it faults",
                    f.name, f.bound, config.bounded_budget
                ));
            }
        }
        let nb = m.behaviour_slots();
        let nr = m.rules.len();
        Ok(Vm {
            index: Index::new(&m),
            behs: (0..nb).map(|_| Beh::inactive()).collect(),
            arb: Contention::new(m.resources.len()),
            due: 0,
            next_join: 1,
            acts: Activations::new(&m.rules),
            held: held::Held::new(nr),
            check_end: Vec::new(),
            queues: Queues::new(nb),
            timers,
            pending: Pending::new(),
            events: Events::default(),
            detector_mark: vec![u64::MAX; m.events.len()],
            sensor_waiters: vec![Vec::new(); m.sensors.len()],
            sensor_changed: vec![0; m.sensors.len()],
            running: Running::default(),
            out: Output::default(),
            counters: Counters {
                ignored: vec![0; nr],
                overran: vec![0; nr],
                skipped: vec![0; nb],
                longest_slice_streak: vec![0; nb],
                refused: vec![0; m.behaviours.len()],
                queued: vec![0; nr],
            },
            warnings,
            scratch: Scratch::default(),
            staged: TickInputs::default(),
            checking: cfg!(debug_assertions),
            tick: 0,
            config,
            inst,
        })
    }

    /// The program's module.
    pub fn module(&self) -> &Module {
        self.inst.program().module()
    }

    /// The behaviour slot `b` is an instance of.
    pub(crate) fn def(&self, b: BehId) -> &rpl_bytecode::module::BehaviourDef {
        &self.module().behaviours[self.index.slot[b.ix()].0 as usize]
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Whether this VM ever issued async-call ticket `t`. A completion for
    /// a ticket never issued is host misuse and refuses the whole tick; a
    /// host API can check it when the completion is staged instead.
    pub fn ticket_issued(&self, t: Ticket) -> bool {
        self.pending.issued(t)
    }

    /// The number of the next tick to run.
    pub fn tick_number(&self) -> u64 {
        self.tick
    }

    /// The first tick, from the next one to run on, at which the VM has
    /// something of its own to do: a timer, a sleeper's wake or deadline,
    /// an event emitted for it, a ready behaviour (also one in `wait
    /// until`), one of its own completions, or the first tick. Every tick
    /// before it that gets no host input runs nothing and traces nothing,
    /// so [`Vm::advance_to`] may jump over it. `tick_number()` when
    /// something is due now (always, with `Config::tick_stats`).
    pub fn next_due_tick(&self) -> u64 {
        // A staged write (`Vm::write`) is an input for the next tick.
        if !self.staged.sensors.is_empty() {
            return self.tick;
        }
        self.due_tick()
    }

    /// [`Vm::next_due_tick`] of the VM's own work alone: what the end of a
    /// tick caches (no write is staged then).
    #[inline]
    fn due_tick(&self) -> u64 {
        let now = self.tick;
        if now == 0
            || self.config.tick_stats
            || self.arb.dirty
            || !self.check_end.is_empty()
            || !self.queues.is_empty_ready()
            || self.events.any_next()
            || self.pending.has_auto()
            || self.held.waiting().iter().any(|&r| self.acts.room(r))
        {
            return now;
        }
        self.queues
            .next_wake()
            .min(self.timers.next_tick())
            .max(now)
    }

    /// Jumps to `tick` over ticks that would be idle: as if [`Vm::tick`]
    /// ran each with no inputs, and with the same trace (none), but in
    /// constant time. It stops early at [`Vm::next_due_tick`], so it never
    /// skips work; returns the tick it reached, the next to run. A tick
    /// before the current one, or past the range of time, leaves it where
    /// it is.
    pub fn advance_to(&mut self, tick: u64) -> u64 {
        let to = tick.min(self.next_due_tick());
        let fits = (to as i64)
            .checked_mul(self.config.period_us)
            .is_some_and(|_| to <= i64::MAX as u64);
        if to > self.tick && fits {
            self.tick = to;
            self.idle_output();
        }
        self.tick
    }

    /// The output of an idle tick: nothing, and the whole budget left.
    #[inline]
    fn idle_output(&mut self) {
        // After the first idle tick in a row, there is nothing to clear;
        // a records buffer a burst left large goes back on the second.
        if !self.out.idle {
            self.clear_output();
        } else if self.out.records.capacity() > KEPT_RECORDS {
            self.out.slack.recycle(&mut self.out.records);
        }
    }

    #[inline(never)]
    fn clear_output(&mut self) {
        let o = &mut self.out;
        o.slack.recycle(&mut o.records);
        o.async_calls.clear();
        o.cancelled.clear();
        o.paused.clear();
        o.resumed.clear();
        o.stats = TickStats {
            budget_left: self.config.budget,
            ..TickStats::default()
        };
        o.idle = true;
    }

    /// The state of behaviour `b`.
    pub fn state(&self, b: BehId) -> State {
        self.behs.get(b.ix()).map_or(State::Inactive, Beh::state)
    }

    /// The level behaviour `b` runs at: the highest of the rules whose
    /// activations own it.
    pub fn level(&self, b: BehId) -> u32 {
        self.behs
            .get(b.ix())
            .and_then(Beh::live)
            .map_or(0, |l| l.level)
    }

    /// The rule that first joined behaviour `b`, while it is live.
    pub fn joined_by(&self, b: BehId) -> Option<RuleId> {
        self.behs
            .get(b.ix())
            .and_then(Beh::live)
            .and_then(|l| l.owners.first())
            .map(|a| a.rule)
    }

    /// The rules whose live activations own behaviour `b`, first joiner
    /// first.
    pub fn owners(&self, b: BehId) -> Vec<RuleId> {
        self.behs
            .get(b.ix())
            .and_then(Beh::live)
            .map_or(Vec::new(), |l| l.owners.iter().map(|a| a.rule).collect())
    }

    /// Behaviour `b`'s thread, while it is live: its frames and
    /// registers, for a debugger.
    pub fn thread(&self, b: BehId) -> Option<&crate::Thread> {
        self.behs.get(b.ix()).and_then(Beh::live).map(|l| &l.thread)
    }

    /// Sets the probe a debugger watches the run with (`crate::probe`),
    /// or takes it away with `None`; returns the one there was. A probed
    /// run does what an unprobed one does.
    pub fn set_probe(
        &mut self,
        probe: Option<Box<dyn crate::probe::Probe>>,
    ) -> Option<Box<dyn crate::probe::Probe>> {
        core::mem::replace(&mut self.inst.probe, probe)
    }

    /// Hands the probe the VM paused in `who`'s run (`running`: its
    /// thread when it is not a behaviour's).
    #[cold]
    pub(super) fn pause(&mut self, who: crate::probe::Runner, running: Option<&crate::Thread>) {
        let Some(mut p) = self.inst.probe.take() else {
            return;
        };
        let thread = match (who, running) {
            (_, Some(t)) => Some(t),
            (crate::probe::Runner::Behaviour(b), None) => self.thread(BehId(b)),
            (crate::probe::Runner::Bounded, None) => None,
        };
        if let Some(thread) = thread {
            p.paused(&crate::probe::Pause {
                who,
                thread,
                vm: self,
            });
        }
        self.inst.probe = Some(p);
    }

    /// The current value of global `g`.
    pub fn global(&self, g: GlobalId) -> Option<&Value> {
        self.inst.globals.get(g.ix())
    }

    /// The behaviour currently holding resource `r`.
    pub fn holder(&self, r: ResourceId) -> Option<BehId> {
        self.arb.holder.get(r.ix()).copied().flatten()
    }

    /// Whether rule `r` has a live activation.
    pub fn rule_live(&self, r: RuleId) -> bool {
        self.acts.is_live(r)
    }

    /// Memory the program holds now: bytes of live strings, and registers
    /// over all live behaviours' threads.
    pub fn memory(&self) -> Memory {
        Memory {
            string_bytes: self.inst.string_bytes(),
            registers: self
                .behs
                .iter()
                .filter_map(Beh::live)
                .map(|l| l.thread.registers())
                .sum(),
            charged_bytes: self.inst.meter().total(),
            limit_bytes: self.inst.meter().memory_limit(),
        }
    }

    /// What the run has counted so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// What the VM noticed about the program when it was created (an
    /// `every` shorter than the tick period, …), for the host to show.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Lines the program logged, oldest first, taken out.
    pub fn take_logs(&mut self) -> Vec<String> {
        core::mem::take(&mut self.inst.host.logs)
    }

    /// The current value of sensor `s`.
    pub fn sensor_value(&self, s: SensorId) -> Option<&Value> {
        self.inst.sensors.get(s.ix())
    }

    /// Sensor `name` as a typed handle, resolved once.
    ///
    /// # Errors
    /// No such sensor, or `T` is not its type.
    pub fn sensor<T: crate::HostType>(&self, name: &str) -> Result<crate::Sensor<T>, HostError> {
        let m = self.module();
        let (i, def) = m
            .sensors
            .iter()
            .enumerate()
            .find(|(_, s)| s.name == name)
            .ok_or_else(|| HostError::UnknownName {
                kind: "sensor",
                name: name.to_owned(),
            })?;
        // A bool sensor's values are ints 0 and 1, and so on: the Rust type
        // must be the sensor's own.
        if let Err(why) = T::shape().matches(def.ty, &m.types) {
            return Err(HostError::HandleType {
                kind: "sensor",
                name: name.to_owned(),
                declared: rpl_bytecode::type_name(&m.types, def.ty),
                asked: why,
            });
        }
        Ok(crate::Sensor::new(rpl_bytecode::ids::SensorId(i as u32)))
    }

    /// The value of sensor `s` as the program sees it.
    pub fn read<T: crate::HostType>(&self, s: crate::Sensor<T>) -> Option<T> {
        self.inst.sensors.get(s.id.ix()).and_then(T::from_value)
    }

    /// Global `name` as a typed handle, resolved once (`Vm::get` reads
    /// it).
    ///
    /// # Errors
    /// No such global, or `T` is not its type.
    pub fn global_handle<T: crate::HostType>(
        &self,
        name: &str,
    ) -> Result<crate::typed::Global<T>, HostError> {
        let m = self.module();
        let id = m.global(name).ok_or_else(|| HostError::UnknownName {
            kind: "global",
            name: name.to_owned(),
        })?;
        let ty = m.globals[id.ix()].ty;
        if let Err(why) = T::shape().matches(ty, &m.types) {
            return Err(HostError::HandleType {
                kind: "global",
                name: name.to_owned(),
                declared: rpl_bytecode::type_name(&m.types, ty),
                asked: why,
            });
        }
        Ok(crate::typed::Global::new(id))
    }

    /// The value of global `g` now.
    pub fn get<T: crate::HostType>(&self, g: crate::typed::Global<T>) -> Option<T> {
        self.global(g.id).and_then(T::from_value)
    }

    /// The value of global `name` now, by name: [`Vm::global_handle`]
    /// and [`Vm::get`] in one call, for a read that is not repeated.
    ///
    /// # Errors
    /// As [`Vm::global_handle`].
    pub fn global_value<T: crate::HostType>(&self, name: &str) -> Result<T, HostError> {
        let g = self.global_handle::<T>(name)?;
        self.get(g).ok_or(HostError::UnknownName {
            kind: "global",
            name: name.to_owned(),
        })
    }

    /// Event `name` as a handle, resolved once.
    ///
    /// # Errors
    /// No such event.
    pub fn event(&self, name: &str) -> Result<crate::Event, HostError> {
        self.module()
            .event(name)
            .map(|id| crate::Event { id })
            .ok_or_else(|| HostError::UnknownName {
                kind: "event",
                name: name.to_owned(),
            })
    }

    /// Behaviour `name` as a handle, resolved once.
    ///
    /// # Errors
    /// No such behaviour.
    pub fn behaviour(&self, name: &str) -> Result<crate::Behaviour, HostError> {
        self.module()
            .behaviour(name)
            .map(|id| crate::Behaviour { id })
            .ok_or_else(|| HostError::UnknownName {
                kind: "behaviour",
                name: name.to_owned(),
            })
    }

    /// The state of behaviour `b`.
    pub fn state_of(&self, b: crate::Behaviour) -> State {
        self.state(b.id)
    }

    /// The host context given to the linker, if it is a `C`.
    pub fn context<C: core::any::Any>(&self) -> Option<&C> {
        self.inst.host.ctx.downcast_ref()
    }

    /// The host context, to change between ticks.
    pub fn context_mut<C: core::any::Any>(&mut self) -> Option<&mut C> {
        self.inst.host.ctx.downcast_mut()
    }

    /// Checks what must hold between ticks (spec/semantics.md §2.11): the
    /// queues, holds, resources and activations agree with each other.
    /// The tests run it after every tick.
    ///
    /// # Errors
    /// The first invariant that does not hold.
    pub fn check_invariants(&self) -> Result<(), String> {
        invariants::check(self)
    }

    /// Whether [`Vm::check_invariants`] runs after every tick, panicking
    /// if one breaks. On by default in debug builds, and so in every test;
    /// tests that count allocations turn it off, since the checker
    /// allocates.
    pub fn set_invariant_checks(&mut self, on: bool) {
        self.checking = on;
    }

    fn now_us(&self) -> i64 {
        (self.tick as i64).saturating_mul(self.config.period_us)
    }

    fn record(&mut self, body: Body) {
        if self.config.trace == Trace::Essential && !body.essential() {
            return;
        }
        let t_us = self.now_us();
        self.out.records.push(Record {
            tick: self.tick,
            t_us,
            ms_decimals: self.config.period_us % 1000 != 0,
            body,
        });
    }

    /// Checks the host's inputs before anything of them is applied, so
    /// that a bad tick changes nothing and loses nothing. `tick` runs this
    /// first; hosts may call it to sort good inputs from bad ones.
    ///
    /// # Errors
    /// The first input that does not fit the program.
    pub fn check_inputs(&self, inputs: &TickInputs) -> Result<(), HostError> {
        // A tick of a VM's own work (a wake, a timer) has no inputs.
        if inputs.is_empty() {
            return Ok(());
        }
        let m = self.module();
        for (s, v) in &inputs.sensors {
            let Some(def) = m.sensors.get(s.ix()) else {
                return Err(HostError::NoSuchSensor(s.0));
            };
            if !v.fits_in(def.ty, &m.types) {
                return Err(HostError::SensorType {
                    sensor: def.name.clone(),
                    ty: def.ty,
                });
            }
        }
        for (e, args) in &inputs.events {
            let Some(def) = m.events.get(e.ix()) else {
                return Err(HostError::NoSuchEvent(e.0));
            };
            if args.len() != def.outputs.len()
                || !args
                    .iter()
                    .zip(&def.outputs)
                    .all(|(a, o)| a.fits_in(o.1, &m.types))
            {
                return Err(HostError::EventArguments {
                    event: def.name.clone(),
                });
            }
        }
        for (t, r) in &inputs.completions {
            let Some((_, ext)) = self.pending.get(*t) else {
                // A ticket issued earlier but no longer pending (its
                // behaviour quit, or it was completed already) is late, not
                // wrong: its completion is ignored. A ticket never issued is
                // host misuse.
                if !self.pending.issued(*t) {
                    return Err(HostError::NoSuchTicket(*t));
                }
                continue;
            };
            if let Ok(v) = r {
                let ret = m.externs[ext as usize].ret;
                if ret != Type::Unit && !v.fits_in(ret, &m.types) {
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
    // Inlined into the host's loop: an idle tick is then a few compares
    // and stores, and the report's fields the host does not read cost
    // nothing. Everything else is out of line (`tick_other`).
    #[inline]
    pub fn tick(&mut self, inputs: &TickInputs) -> Result<TickReport<'_>, HostError> {
        // The common idle tick, one of a run of them: no inputs, nothing
        // due, and the last report already the idle one.
        // (A staged write clears `out.idle`: `Vm::write`.)
        if self.out.idle
            && self.due > self.tick
            && inputs.is_empty()
            && !self.checking
            && (self.tick as i64)
                .checked_mul(self.config.period_us)
                .is_some()
            && self.out.records.capacity() <= KEPT_RECORDS
        {
            self.tick += 1;
            return Ok(self.last_report());
        }
        self.tick_other(inputs)?;
        Ok(self.last_report())
    }

    /// Any tick but one of a run of idle ticks, which [`Vm::tick`] takes.
    #[inline(never)]
    fn tick_other(&mut self, inputs: &TickInputs) -> Result<(), HostError> {
        if !self.staged.sensors.is_empty() {
            return self.tick_staged(inputs);
        }
        // An idle tick does nothing: the same report, without the phases.
        // Debug builds (every test) run the phases anyway and check below
        // that the tick was idle indeed.
        let idle = self.due > self.tick && (inputs.is_empty() || self.changes_nothing(inputs));
        if idle && !self.checking {
            if (self.tick as i64)
                .checked_mul(self.config.period_us)
                .is_none()
            {
                return Err(HostError::TimeOverflow { tick: self.tick });
            }
            self.tick += 1;
            self.idle_output();
            return Ok(());
        }
        self.tick_phases(inputs, idle)
    }

    /// Whether `inputs` change nothing: no events, no completions, and only
    /// sensor writes of the values the sensors have (a host that writes
    /// every sensor every tick). Then a tick with nothing due is idle.
    // Out of line: the idle tick with no inputs at all stays small.
    #[inline(never)]
    fn changes_nothing(&self, inputs: &TickInputs) -> bool {
        inputs.events.is_empty()
            && inputs.completions.is_empty()
            && inputs.sensors.iter().all(|(s, v)| {
                self.inst
                    .sensors
                    .get(s.ix())
                    .is_some_and(|held| writes::same(held, v))
            })
    }

    /// A tick that runs its phases; `idle` when it should have been idle
    /// (debug builds check that it was).
    #[inline(never)]
    fn tick_phases(&mut self, inputs: &TickInputs, idle: bool) -> Result<(), HostError> {
        // A tick of the VM's own work (a wake, a timer) has no inputs: no
        // call into the check, whose frame alone costs more than the test.
        if !inputs.is_empty() {
            self.check_inputs(inputs)?;
        }
        if (self.tick as i64)
            .checked_mul(self.config.period_us)
            .is_none()
        {
            return Err(HostError::TimeOverflow { tick: self.tick });
        }
        self.out.slack.recycle(&mut self.out.records);
        self.out.async_calls.clear();
        self.out.cancelled.clear();
        self.out.paused.clear();
        self.out.resumed.clear();
        self.out.stats = TickStats {
            budget_left: self.config.budget,
            ..TickStats::default()
        };
        self.out.idle = false;
        self.inst.effects.new_tick();
        let now = self.now_us();
        self.inst.clock = Clock {
            tick: self.tick,
            now_us: now,
            // Each term below a day first: a public `start_us` of any value
            // cannot overflow the sum.
            clock_us: (self.config.start_us.rem_euclid(DAY_US) + now.rem_euclid(DAY_US))
                .rem_euclid(DAY_US),
            period_us: self.config.period_us,
        };

        // 1. Latch sensors; 2. collect; 3. dispatch.
        let detectors = self.latch(inputs);
        self.complete_all(inputs);
        self.collect(inputs, &detectors);
        if !self.scratch.late_faults.is_empty() {
            for (who, message, origin) in core::mem::take(&mut self.scratch.late_faults) {
                self.fault(who, message, Some(origin));
            }
        }
        self.scratch.detectors = detectors;
        self.dispatch();

        // 4. Arbitrate.
        if self.arb.dirty {
            self.arbitrate();
        }

        // 5. Execute.
        self.execute();

        // End of tick. A preempting activation that just ended, or a
        // resource freed this tick, is settled now: at the end of a tick no
        // resource is held while a higher-level behaviour waits for it.
        // What that makes running runs now, once: it may end and free
        // more, so this goes on until nothing changes (each pass runs a
        // behaviour that had not run this tick, so it ends).
        self.settle();
        while self.arb.dirty {
            self.arbitrate();
            if !self.run_ready() {
                break;
            }
            self.settle();
        }
        if self.config.tick_stats {
            let s = self.out.stats;
            self.record(Body::TickStats {
                instructions: s.instructions,
                bounded_instructions: s.bounded_instructions,
                budget_left: s.budget_left,
                threads_run: s.threads_run,
                skipped: s.skipped,
            });
        }
        if idle {
            let o = &self.out;
            assert!(
                o.records.is_empty()
                    && o.async_calls.is_empty()
                    && o.cancelled.is_empty()
                    && o.paused.is_empty()
                    && o.resumed.is_empty()
                    && o.stats.instructions == 0
                    && o.stats.bounded_instructions == 0,
                "tick {} was not idle, though next_due_tick() said {}: {:?}",
                self.tick,
                self.next_due_tick(),
                o.records
            );
        }
        self.tick += 1;
        self.due = self.due_tick();
        // A tick that traced nothing changed no state the checker sees
        // (a change of state, hold, activation or resource is traced), so
        // only those ticks are checked, and one in 4096 besides.
        if self.checking && (!self.out.records.is_empty() || self.tick % 4096 == 0) {
            if let Err(e) = self.check_invariants() {
                panic!(
                    "scheduler invariant broken after tick {}: {e}",
                    self.tick - 1
                );
            }
        }
        Ok(())
    }

    /// The report of the last tick run.
    pub fn last_report(&self) -> TickReport<'_> {
        TickReport {
            tick: self.tick.saturating_sub(1),
            records: &self.out.records,
            async_calls: &self.out.async_calls,
            cancelled: &self.out.cancelled,
            paused: &self.out.paused,
            resumed: &self.out.resumed,
            stats: self.out.stats,
        }
    }
}

#[cfg(test)]
mod slack_tests {
    use super::{Slack, KEPT_RECORDS, SLACK_TICKS};
    use alloc::vec::Vec;

    /// A buffer a one-off burst left large is given back in steps; one
    /// that a periodic burst refills keeps its memory (no churn).
    #[test]
    fn a_burst_is_given_back_and_a_periodic_refill_is_not() {
        let mut v: Vec<u64> = Vec::with_capacity(8 * KEPT_RECORDS);
        let cap = v.capacity();
        let mut s = Slack::default();
        for _ in 0..SLACK_TICKS - 1 {
            v.push(1);
            s.recycle(&mut v);
        }
        assert_eq!(v.capacity(), cap, "not yet");
        s.recycle(&mut v);
        assert!(
            v.capacity() <= cap / 2 && v.capacity() >= KEPT_RECORDS,
            "{}",
            v.capacity()
        );
        let mut periodic: Vec<u64> = Vec::with_capacity(8 * KEPT_RECORDS);
        let cap = periodic.capacity();
        let mut s = Slack::default();
        for t in 0..10 * SLACK_TICKS {
            if t % (SLACK_TICKS / 2) == 0 {
                periodic.extend(core::iter::repeat_n(0, cap / 2));
            }
            s.recycle(&mut periodic);
        }
        assert_eq!(
            periodic.capacity(),
            cap,
            "refilled every {} ticks",
            SLACK_TICKS / 2
        );
    }
}
