//! The real-time runtime: a dedicated thread that ticks a [`Vm`] at its
//! configured period (`Config::period_us`, the one source of the period)
//! against absolute deadlines (tick `k` is due at `start + k × period`, so
//! lateness never accumulates into drift).
//!
//! What it promises:
//! - **Bounded queues.** Inputs go in through a bounded queue: a full one
//!   refuses with [`SendError::Full`], handing the input back; a tick takes
//!   what was queued when it began, so a fast sender cannot hold it back.
//!   Outputs come
//!   out through a bounded queue: when nobody reads, a tick's output is
//!   merged into the next one, its trace records are dropped and counted
//!   (`TickOutput::dropped_records`, [`RuntimeStats::records_dropped`]),
//!   and its actions (async calls, cancellations, pauses) are kept.
//! - **Nothing accepted is lost.** Once [`Runtime::shutdown`] begins,
//!   `send` refuses; every input accepted before is applied in the last
//!   tick, and outputs nobody read are handed back.
//! - **No lock on the tick path.** Statistics are atomics and a histogram
//!   ([`RuntimeStats`]); a monitor can poll them in a tight loop.
//! - **A live view.** [`Runtime::query`] asks the tick thread for a
//!   [`Snapshot`] (behaviour states, globals, resource holders) after its
//!   next tick.
//! - **Host panics are contained**: a host function that panics faults the
//!   behaviour that called it (the VM catches it), and the VM lives on.

mod extern_timer;
mod sim_clock;
mod stats;

pub use extern_timer::{ExternStats, ExternTimer};
pub use sim_clock::SimClock;
pub use stats::RuntimeStats;

use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use rpl_bytecode::ids::{BehId, GlobalId, ResourceId};
use rpl_bytecode::Value;
use rpl_vm::{AsyncCall, Record, State, TickInputs, Ticket, Vm};
use stats::Shared;
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::SeqCst};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use rpl_vm::Input;

/// What one tick produced (and, after a full output queue, the ticks
/// merged into it).
#[derive(Clone, Debug, Default)]
pub struct TickOutput {
    /// The tick that produced it.
    pub tick: u64,
    /// The tick's trace records.
    pub records: Vec<Record>,
    /// Async calls started: actions for the host to begin.
    pub async_calls: Vec<AsyncCall>,
    /// Async calls cancelled (their behaviour ended): stop the action.
    pub cancelled: Vec<Ticket>,
    /// Async calls whose behaviour was suspended or preempted: pause the
    /// action (semantics §2.5).
    pub paused: Vec<Ticket>,
    /// Paused async calls whose behaviour continues: carry on.
    pub resumed: Vec<Ticket>,
    /// Inputs the VM refused (host misuse), with why; the others applied.
    pub refused: Vec<(Input, String)>,
    /// Earlier ticks merged into this output because the output queue was
    /// full: their actions are here, their records were dropped.
    pub merged_ticks: u64,
    /// Trace records dropped with them.
    pub dropped_records: u64,
    /// Refused-input reports dropped with them.
    pub dropped_refusals: u64,
}

impl TickOutput {
    /// Folds `later` into this output, which the queue had no room for:
    /// actions are kept (a call cancelled before the host heard of it is
    /// dropped with its cancellation), records and refusals are counted.
    fn absorb(&mut self, later: TickOutput) {
        self.merged_ticks += 1 + later.merged_ticks;
        self.dropped_records += self.records.len() as u64 + later.dropped_records;
        self.dropped_refusals += self.refused.len() as u64 + later.dropped_refusals;
        self.tick = later.tick;
        self.records = later.records;
        self.refused = later.refused;
        self.async_calls.extend(later.async_calls);
        for t in later.cancelled {
            match self.async_calls.iter().position(|c| c.ticket == t) {
                Some(i) => {
                    self.async_calls.remove(i);
                    self.paused.retain(|&p| p != t);
                    self.resumed.retain(|&p| p != t);
                }
                None => self.cancelled.push(t),
            }
        }
        for t in later.paused {
            match self.resumed.iter().position(|&r| r == t) {
                Some(i) => {
                    self.resumed.remove(i);
                }
                None => self.paused.push(t),
            }
        }
        for t in later.resumed {
            match self.paused.iter().position(|&p| p == t) {
                Some(i) => {
                    self.paused.remove(i);
                }
                None => self.resumed.push(t),
            }
        }
    }
}

/// Why [`Inputs::send`] refused an input; it is handed back.
#[derive(Clone, Debug, PartialEq)]
pub enum SendError {
    /// The input queue is full: the VM is not keeping up with the host.
    Full(Input),
    /// The Runtime is stopping or has stopped.
    Stopped(Input),
}

impl SendError {
    /// The input that was not sent.
    pub fn into_input(self) -> Input {
        match self {
            SendError::Full(i) | SendError::Stopped(i) => i,
        }
    }
}

impl fmt::Display for SendError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SendError::Full(_) => f.write_str("the Runtime's input queue is full"),
            SendError::Stopped(_) => f.write_str("the Runtime is stopping"),
        }
    }
}

impl std::error::Error for SendError {}

/// Why a Runtime could not start or answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RuntimeError {
    /// The VM's period is outside 1 µs ..= 1 h.
    Period {
        /// The period asked for.
        period_us: i64,
    },
    /// A queue capacity of zero.
    Capacity {
        /// `"input"` or `"output"`.
        queue: &'static str,
    },
    /// The thread could not start, or its start hook failed.
    Start(String),
    /// The tick thread did not answer a query in time.
    Timeout,
    /// The tick thread has stopped.
    Stopped,
}

impl fmt::Display for RuntimeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RuntimeError::Period { period_us } => write!(
                f,
                "a tick period of {period_us} µs is outside 1 µs ..= 1 h (set `Config::period_us`)"
            ),
            RuntimeError::Capacity { queue } => {
                write!(f, "the {queue} queue needs room for at least one entry")
            }
            RuntimeError::Start(m) => write!(f, "the tick thread did not start: {m}"),
            RuntimeError::Timeout => f.write_str("the tick thread did not answer in time"),
            RuntimeError::Stopped => f.write_str("the tick thread has stopped"),
        }
    }
}

impl std::error::Error for RuntimeError {}

/// The longest period a Runtime accepts.
pub const MAX_PERIOD_US: i64 = 3_600_000_000;

/// What the tick thread saw after one of its ticks ([`Runtime::query`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The tick just run.
    pub tick: u64,
    /// Every behaviour, by name, with its state.
    pub behaviours: Vec<(String, State)>,
    /// Every global, by name, with its value.
    pub globals: Vec<(String, Value)>,
    /// Every resource, by name, with the behaviour holding it.
    pub resources: Vec<(String, Option<String>)>,
}

impl Snapshot {
    fn of(vm: &Vm) -> Snapshot {
        let m = vm.module();
        Snapshot {
            tick: vm.tick_number().saturating_sub(1),
            behaviours: BehId::rows(m.behaviour_slots())
                .map(|b| (m.slot_name(b.0).into_owned(), vm.state(b)))
                .collect(),
            globals: GlobalId::rows(m.globals.len())
                .filter_map(|g| Some((m.globals[g.ix()].name.clone(), vm.global(g)?.clone())))
                .collect(),
            resources: ResourceId::rows(m.resources.len())
                .map(|r| {
                    let who = vm.holder(r).map(|b| m.slot_name(b.0).into_owned());
                    (m.resources[r.ix()].clone(), who)
                })
                .collect(),
        }
    }
}

/// What [`Runtime::shutdown`] gives back.
pub struct Shutdown {
    /// The VM, after its last tick (`None` only if the tick thread died,
    /// which would be a bug in RPL).
    pub vm: Option<Vm>,
    /// The statistics at the end.
    pub stats: RuntimeStats,
    /// Outputs nobody had read, oldest first.
    pub unread: Vec<TickOutput>,
}

/// What the host and the tick thread share.
struct Gate {
    /// Set when shutdown begins: `send` refuses from then on.
    closing: AtomicBool,
    /// Sends past the `closing` check and not yet queued.
    sending: AtomicUsize,
    /// Set once every accepted send is queued: the thread's next tick is
    /// its last.
    stop: AtomicBool,
    stats: Shared,
}

/// A cheap handle for sending inputs from any thread.
#[derive(Clone)]
pub struct Inputs {
    tx: Sender<Input>,
    gate: Arc<Gate>,
}

impl Inputs {
    /// Queues `input` for the next tick.
    ///
    /// # Errors
    /// The queue is full or the Runtime is stopping; the input comes back.
    pub fn send(&self, input: Input) -> Result<(), SendError> {
        let g = &self.gate;
        g.sending.fetch_add(1, SeqCst);
        let r = if g.closing.load(SeqCst) {
            Err(SendError::Stopped(input))
        } else {
            self.tx.try_send(input).map_err(|e| match e {
                TrySendError::Full(i) => SendError::Full(i),
                TrySendError::Disconnected(i) => SendError::Stopped(i),
            })
        };
        g.sending.fetch_sub(1, SeqCst);
        if r.is_err() {
            g.stats.inputs_refused.fetch_add(1, SeqCst);
        }
        r
    }
}

/// How to start a [`Runtime`]: `Runtime::builder(vm)…spawn()`.
pub struct Builder {
    vm: Vm,
    input_capacity: usize,
    output_capacity: usize,
    initial: Vec<Input>,
    on_start: Option<Box<dyn FnOnce() -> Result<(), String> + Send>>,
    observer: Option<Observer>,
    clock: Option<Arc<SimClock>>,
}

/// Sees every tick on the tick thread, after it ran, with the inputs the
/// VM was given: what a recorder needs. It runs inside the tick's time.
pub type Observer = Box<dyn FnMut(&Vm, &TickInputs) + Send>;

impl Builder {
    /// Inputs the queue holds before `send` refuses (default 4096).
    pub fn input_capacity(mut self, n: usize) -> Builder {
        self.input_capacity = n;
        self
    }

    /// Tick outputs the queue holds before ticks are merged (default 1024).
    pub fn output_capacity(mut self, n: usize) -> Builder {
        self.output_capacity = n;
        self
    }

    /// An input applied in tick 0, before any detector runs: a sensor's
    /// first value, so that tick 0 does not see a zero the robot never
    /// had.
    pub fn initial(mut self, input: Input) -> Builder {
        self.initial.push(input);
        self
    }

    /// Runs `f` on the tick thread before its first tick: the place to set
    /// its OS scheduling (for instance `SCHED_FIFO` through
    /// `libc::sched_setscheduler` on a PREEMPT_RT kernel, where permitted)
    /// and its CPU affinity. An error, or a panic, stops the start and
    /// `spawn` returns it.
    pub fn on_thread_start(
        mut self,
        f: impl FnOnce() -> Result<(), String> + Send + 'static,
    ) -> Builder {
        self.on_start = Some(Box::new(f));
        self
    }

    /// Calls `f` on the tick thread after every tick, with the VM (its
    /// `last_report`) and the inputs it was given, before the tick's
    /// output is sent. A live run records with it: unlike the output
    /// queue, it never merges or drops a tick. Keep it short (format and
    /// hand off; no I/O that can block).
    pub fn observe(mut self, f: impl FnMut(&Vm, &TickInputs) + Send + 'static) -> Builder {
        self.observer = Some(Box::new(f));
        self
    }

    /// Ticks follow `clock` (simulation time) instead of the wall clock:
    /// tick `k` runs once the clock is `k × period` past its first
    /// reading. Until the clock is first read, no tick runs.
    pub fn clock(mut self, clock: Arc<SimClock>) -> Builder {
        self.clock = Some(clock);
        self
    }

    /// Starts the tick thread.
    ///
    /// # Errors
    /// A period outside 1 µs ..= 1 h, a zero capacity, or a thread that
    /// did not start.
    pub fn spawn(self) -> Result<Runtime, RuntimeError> {
        let period_us = self.vm.config().period_us;
        if !(1..=MAX_PERIOD_US).contains(&period_us) {
            return Err(RuntimeError::Period { period_us });
        }
        if self.input_capacity == 0 {
            return Err(RuntimeError::Capacity { queue: "input" });
        }
        if self.output_capacity == 0 {
            return Err(RuntimeError::Capacity { queue: "output" });
        }
        let period = Duration::from_micros(period_us as u64);
        let (tx, rx) = bounded::<Input>(self.input_capacity);
        let (out_tx, outputs) = bounded::<TickOutput>(self.output_capacity);
        let (query_tx, query_rx) = bounded::<Sender<Snapshot>>(16);
        let (started_tx, started_rx) = bounded::<Result<(), String>>(1);
        let gate = Arc::new(Gate {
            closing: AtomicBool::new(false),
            sending: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            stats: Shared::new(),
        });
        let shared = gate.clone();
        let Builder {
            mut vm,
            initial,
            on_start,
            observer,
            clock,
            ..
        } = self;
        let thread = std::thread::Builder::new()
            .name("rpl-tick".into())
            .spawn(move || {
                if let Some(f) = on_start {
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
                        .unwrap_or_else(|_| Err("the start hook panicked".into()));
                    let failed = r.is_err();
                    let _ = started_tx.send(r);
                    if failed {
                        return vm;
                    }
                } else {
                    let _ = started_tx.send(Ok(()));
                }
                let mut ticker = Ticker {
                    rx,
                    out: out_tx,
                    queries: query_rx,
                    backlog: None,
                    observer,
                };
                ticker.run(&mut vm, initial, period, clock.as_deref(), &shared);
                vm
            })
            .map_err(|e| RuntimeError::Start(e.to_string()))?;
        match started_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(m)) => {
                let _ = thread.join();
                return Err(RuntimeError::Start(m));
            }
            Err(_) => return Err(RuntimeError::Start("the tick thread died".into())),
        }
        Ok(Runtime {
            tx,
            outputs,
            queries: query_tx,
            gate,
            thread: Some(thread),
        })
    }
}

/// The tick thread's side.
struct Ticker {
    rx: Receiver<Input>,
    out: Sender<TickOutput>,
    queries: Receiver<Sender<Snapshot>>,
    /// An output the queue had no room for, waiting for the next tick.
    backlog: Option<TickOutput>,
    observer: Option<Observer>,
}

impl Ticker {
    fn run(
        &mut self,
        vm: &mut Vm,
        initial: Vec<Input>,
        period: Duration,
        clock: Option<&SimClock>,
        gate: &Gate,
    ) {
        let start = Instant::now();
        let mut pending = initial;
        for k in 0u32.. {
            // Deadlines past `Instant`'s range end the run (centuries away
            // at the longest period).
            let Some(mut deadline) = period.checked_mul(k).and_then(|d| start.checked_add(d))
            else {
                return;
            };
            match clock {
                // Simulation time: due when the clock is k periods past its
                // origin, or at once when the run is stopping.
                Some(c) => {
                    let offset = period.as_micros() as i64 * i64::from(k);
                    deadline = loop {
                        if let Some(moved) = c.wait_past(offset, Duration::from_millis(20)) {
                            break moved;
                        }
                        if gate.stop.load(SeqCst) {
                            break Instant::now();
                        }
                    };
                }
                None => {
                    let now = Instant::now();
                    if now < deadline {
                        std::thread::sleep(deadline - now);
                    }
                }
            }
            let began = Instant::now();
            // Read before draining: every send accepted before the stop is
            // already in the queue.
            let stop = gate.stop.load(SeqCst);
            // What is queued now, and no more: a host that keeps sending
            // must not keep the tick from starting (its inputs wait for the
            // next tick). The last tick takes everything; sends have ended.
            let n = if stop { usize::MAX } else { self.rx.len() };
            pending.extend(self.rx.try_iter().take(n));
            let out = tick(vm, std::mem::take(&mut pending), self.observer.as_mut());
            let ended = Instant::now();
            // Overruns are a wall-clock notion: a simulated clock that jumps
            // ahead makes ticks run back to back, which is not one.
            let next = period
                .checked_mul(k.saturating_add(1))
                .and_then(|d| start.checked_add(d))
                .filter(|_| clock.is_none());
            // Counted before its output is out: a host that has a tick's
            // output sees that tick in the statistics.
            gate.stats.tick(
                began.saturating_duration_since(deadline),
                ended - began,
                next.is_some_and(|n| ended > n),
            );
            self.deliver(out, gate);
            while let Ok(reply) = self.queries.try_recv() {
                let _ = reply.try_send(Snapshot::of(vm));
            }
            if stop {
                if let Some(b) = self.backlog.take() {
                    // The host gets it from `shutdown`'s unread outputs.
                    let _ = self.out.send_timeout(b, Duration::from_secs(1));
                }
                return;
            }
        }
    }

    fn deliver(&mut self, out: TickOutput, gate: &Gate) {
        let out = match self.backlog.take() {
            Some(mut b) => {
                b.absorb(out);
                b
            }
            None => out,
        };
        if let Err(TrySendError::Full(mut o) | TrySendError::Disconnected(mut o)) =
            self.out.try_send(out)
        {
            gate.stats.dropped(o.records.len() as u64);
            o.dropped_records += o.records.len() as u64;
            o.dropped_refusals += o.refused.len() as u64;
            o.records.clear();
            o.refused.clear();
            self.backlog = Some(o);
        }
    }
}

fn apply(inputs: &mut TickInputs, i: Input) {
    inputs.push(i);
}

/// Runs one tick with `pending`, refusing (and reporting) only the inputs
/// that do not fit.
fn tick(vm: &mut Vm, pending: Vec<Input>, observer: Option<&mut Observer>) -> TickOutput {
    let mut inputs = TickInputs::default();
    for i in &pending {
        apply(&mut inputs, i.clone());
    }
    let mut refused = Vec::new();
    // Almost always every input fits: one check. Otherwise each is checked
    // on its own, so that one bad input loses no good one.
    let accepted = if vm.check_inputs(&inputs).is_ok() {
        pending
    } else {
        inputs.clear();
        let mut accepted = Vec::new();
        for i in pending {
            let mut one = TickInputs::default();
            apply(&mut one, i.clone());
            match vm.check_inputs(&one) {
                Ok(()) => {
                    apply(&mut inputs, i.clone());
                    accepted.push(i);
                }
                Err(e) => refused.push((i, e.to_string())),
            }
        }
        accepted
    };
    let out = match vm.tick(&inputs) {
        Ok(r) => TickOutput {
            tick: r.tick,
            records: r.records.to_vec(),
            async_calls: r.async_calls.to_vec(),
            cancelled: r.cancelled.to_vec(),
            paused: r.paused.to_vec(),
            resumed: r.resumed.to_vec(),
            refused,
            ..TickOutput::default()
        },
        // The inputs were checked one by one, so only a tick past virtual
        // time's range gets here. Nothing ran: every input comes back.
        Err(e) => {
            let why = e.to_string();
            refused.extend(accepted.into_iter().map(|i| (i, why.clone())));
            TickOutput {
                tick: vm.tick_number(),
                refused,
                ..TickOutput::default()
            }
        }
    };
    // A refused tick ran nothing: there is nothing to observe.
    if let (Some(f), true) = (observer, vm.tick_number() > out.tick) {
        f(vm, &inputs);
    }
    out
}

/// A VM ticking on its own thread.
pub struct Runtime {
    tx: Sender<Input>,
    outputs: Receiver<TickOutput>,
    queries: Sender<Sender<Snapshot>>,
    gate: Arc<Gate>,
    thread: Option<JoinHandle<Vm>>,
}

impl Runtime {
    /// How to start one: queue capacities, initial inputs, a start hook.
    pub fn builder(vm: Vm) -> Builder {
        Builder {
            vm,
            input_capacity: 4096,
            output_capacity: 1024,
            initial: Vec::new(),
            on_start: None,
            observer: None,
            clock: None,
        }
    }

    /// Starts ticking `vm` every `vm.config().period_us` on a new thread,
    /// with the default queues.
    ///
    /// # Errors
    /// As [`Builder::spawn`].
    pub fn spawn(vm: Vm) -> Result<Runtime, RuntimeError> {
        Runtime::builder(vm).spawn()
    }

    /// A handle for sending inputs, cloneable across threads.
    pub fn inputs(&self) -> Inputs {
        Inputs {
            tx: self.tx.clone(),
            gate: self.gate.clone(),
        }
    }

    /// Every tick's output, in order.
    pub fn outputs(&self) -> &Receiver<TickOutput> {
        &self.outputs
    }

    /// Timing and accounting so far, read without a lock.
    pub fn stats(&self) -> RuntimeStats {
        self.gate.stats.snapshot()
    }

    /// What the VM holds after the tick thread's next tick.
    ///
    /// # Errors
    /// No answer within `timeout`, or the thread has stopped.
    pub fn query(&self, timeout: Duration) -> Result<Snapshot, RuntimeError> {
        let (tx, rx) = bounded(1);
        self.queries.try_send(tx).map_err(|e| match e {
            TrySendError::Full(_) => RuntimeError::Timeout,
            TrySendError::Disconnected(_) => RuntimeError::Stopped,
        })?;
        rx.recv_timeout(timeout).map_err(|e| {
            if e.is_timeout() {
                RuntimeError::Timeout
            } else {
                RuntimeError::Stopped
            }
        })
    }

    /// Stops after one last tick that applies every input accepted before
    /// this call (`send` refuses from the moment it begins), and gives back
    /// the VM, the final statistics and the outputs nobody read.
    pub fn shutdown(mut self) -> Shutdown {
        let (vm, unread) = self.stop();
        Shutdown {
            vm,
            stats: self.stats(),
            unread,
        }
    }

    /// Stops the tick thread; the VM and the outputs not read before.
    fn stop(&mut self) -> (Option<Vm>, Vec<TickOutput>) {
        let g = &self.gate;
        g.closing.store(true, SeqCst);
        // A send that passed the check before it was set finishes first.
        while g.sending.load(SeqCst) != 0 {
            std::thread::yield_now();
        }
        g.stop.store(true, SeqCst);
        let mut unread = Vec::new();
        let Some(t) = self.thread.take() else {
            return (None, unread);
        };
        // The last tick may wait for room for its output: make some.
        while !t.is_finished() {
            unread.extend(self.outputs.try_iter());
            std::thread::sleep(Duration::from_micros(200));
        }
        let vm = t.join().ok();
        unread.extend(self.outputs.try_iter());
        (vm, unread)
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop();
        }
    }
}
