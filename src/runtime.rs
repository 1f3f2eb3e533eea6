//! The real-time runtime: a dedicated thread that ticks a [`Vm`] at a fixed
//! period against absolute deadlines (tick `k` is due at `start + k ×
//! period`, so lateness never accumulates into drift).
//!
//! Inputs, injected events and async completions come in over a crossbeam
//! channel; every tick's records and async calls go out over another.
//! Statistics (overruns, lateness percentiles, the slowest tick) sit behind
//! a parking_lot mutex. [`Runtime::shutdown`] stops after a last tick that
//! applies everything the host sent before it: nothing is lost.

use crossbeam_channel::{unbounded, Receiver, Sender};
use parking_lot::Mutex;
use rpl_bytecode::Value;
use rpl_vm::{AsyncCall, Record, TickInputs, Ticket, Vm};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Something the host sends to the running VM.
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    Sensor(u32, Value),
    Event(u32, Vec<Value>),
    Complete(Ticket, Result<Value, String>),
}

/// What one tick produced.
#[derive(Clone, Debug)]
pub struct TickOutput {
    pub tick: u64,
    pub records: Vec<Record>,
    pub async_calls: Vec<AsyncCall>,
    pub cancelled: Vec<Ticket>,
    /// Async calls whose behaviour was suspended or preempted: pause the
    /// action (semantics §2.5).
    pub paused: Vec<Ticket>,
    /// Paused async calls whose behaviour continues: carry on.
    pub resumed: Vec<Ticket>,
    /// Inputs the VM refused (host misuse), with why; the others applied.
    pub refused: Vec<(Input, String)>,
}

/// Timing of the runtime thread. Lateness is how long after its deadline a
/// tick started.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RuntimeStats {
    pub ticks: u64,
    /// Ticks that ended after the next tick's deadline.
    pub overruns: u64,
    pub lateness_p50: Duration,
    pub lateness_p99: Duration,
    pub lateness_max: Duration,
    /// The longest a tick took to run.
    pub worst_tick: Duration,
}

enum Msg {
    Input(Input),
    Stop,
}

/// A VM ticking on its own thread.
pub struct Runtime {
    tx: Sender<Msg>,
    outputs: Receiver<TickOutput>,
    stats: Arc<Mutex<Samples>>,
    thread: Option<JoinHandle<Vm>>,
}

/// A cheap handle for sending inputs from any thread.
#[derive(Clone)]
pub struct Inputs {
    tx: Sender<Msg>,
}

impl Inputs {
    /// Queues `input` for the next tick. Returns false if the runtime has
    /// stopped.
    pub fn send(&self, input: Input) -> bool {
        self.tx.send(Msg::Input(input)).is_ok()
    }
}

#[derive(Default)]
struct Samples {
    ticks: u64,
    overruns: u64,
    /// Lateness of recent ticks in microseconds (a ring of the last 65536).
    lateness_us: Vec<u32>,
    next: usize,
    max: Duration,
    worst: Duration,
}

const RING: usize = 1 << 16;

impl Samples {
    fn add(&mut self, late: Duration, took: Duration, overrun: bool) {
        self.ticks += 1;
        self.overruns += overrun as u64;
        self.max = self.max.max(late);
        self.worst = self.worst.max(took);
        let us = late.as_micros().min(u32::MAX as u128) as u32;
        if self.lateness_us.len() < RING {
            self.lateness_us.push(us);
        } else {
            self.lateness_us[self.next] = us;
        }
        self.next = (self.next + 1) % RING;
    }

    fn snapshot(&self) -> RuntimeStats {
        let mut v = self.lateness_us.clone();
        v.sort_unstable();
        let pct = |p: usize| {
            v.get((v.len().saturating_sub(1)) * p / 100)
                .map_or(Duration::ZERO, |&us| Duration::from_micros(us as u64))
        };
        RuntimeStats {
            ticks: self.ticks,
            overruns: self.overruns,
            lateness_p50: pct(50),
            lateness_p99: pct(99),
            lateness_max: self.max,
            worst_tick: self.worst,
        }
    }
}

fn apply(inputs: &mut TickInputs, i: Input) {
    match i {
        Input::Sensor(s, v) => inputs.sensors.push((s, v)),
        Input::Event(e, a) => inputs.events.push((e, a)),
        Input::Complete(t, r) => inputs.completions.push((t, r)),
    }
}

/// Runs one tick with `pending`, refusing (and reporting) only the inputs
/// that do not fit.
fn tick(vm: &mut Vm, pending: Vec<Input>, out: &Sender<TickOutput>) {
    let mut inputs = TickInputs::default();
    let mut refused = Vec::new();
    for i in pending {
        let mut one = TickInputs::default();
        apply(&mut one, i.clone());
        match vm.check_inputs(&one) {
            Ok(()) => apply(&mut inputs, i),
            Err(e) => refused.push((i, e.to_string())),
        }
    }
    if let Ok(r) = vm.tick(&inputs) {
        let _ = out.send(TickOutput {
            tick: r.tick,
            records: r.records.to_vec(),
            async_calls: r.async_calls.to_vec(),
            cancelled: r.cancelled.to_vec(),
            paused: r.paused.to_vec(),
            resumed: r.resumed.to_vec(),
            refused,
        });
    }
}

impl Runtime {
    /// Starts ticking `vm` every `period` on a new thread.
    pub fn spawn(mut vm: Vm, period: Duration) -> Runtime {
        let (tx, rx) = unbounded::<Msg>();
        let (out_tx, outputs) = unbounded::<TickOutput>();
        let stats = Arc::new(Mutex::new(Samples::default()));
        let shared = stats.clone();
        let period = period.max(Duration::from_micros(1));
        let thread = std::thread::spawn(move || {
            let start = Instant::now();
            let mut k: u32 = 0;
            loop {
                let deadline = start + period * k;
                let now = Instant::now();
                if now < deadline {
                    std::thread::sleep(deadline - now);
                }
                let began = Instant::now();
                let mut pending = Vec::new();
                let mut stop = false;
                while let Ok(m) = rx.try_recv() {
                    match m {
                        Msg::Input(i) => pending.push(i),
                        Msg::Stop => {
                            stop = true;
                            break;
                        }
                    }
                }
                tick(&mut vm, pending, &out_tx);
                let ended = Instant::now();
                shared.lock().add(
                    began.saturating_duration_since(deadline),
                    ended - began,
                    ended > start + period * (k + 1),
                );
                if stop {
                    return vm;
                }
                k = k.wrapping_add(1);
            }
        });
        Runtime {
            tx,
            outputs,
            stats,
            thread: Some(thread),
        }
    }

    /// A handle for sending inputs, cloneable across threads.
    pub fn inputs(&self) -> Inputs {
        Inputs {
            tx: self.tx.clone(),
        }
    }

    /// Every tick's output, in order.
    pub fn outputs(&self) -> &Receiver<TickOutput> {
        &self.outputs
    }

    /// Timing so far.
    pub fn stats(&self) -> RuntimeStats {
        self.stats.lock().snapshot()
    }

    /// Stops after one last tick that applies every input sent before this
    /// call, and returns the VM with the final statistics.
    pub fn shutdown(mut self) -> (Option<Vm>, RuntimeStats) {
        let _ = self.tx.send(Msg::Stop);
        let vm = self.thread.take().and_then(|t| t.join().ok());
        (vm, self.stats())
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            let _ = self.tx.send(Msg::Stop);
            let _ = t.join();
        }
    }
}

/// Measures how long host externs take, and counts the calls that take
/// longer than a budget as overruns. Wrap each extern's closure with
/// [`ExternTimer::wrap`] before giving it to the `Linker`. The timing is the
/// host's: nothing the program sees depends on it.
#[derive(Clone)]
pub struct ExternTimer {
    budget: Duration,
    stats: Arc<Mutex<std::collections::BTreeMap<String, ExternStats>>>,
}

/// What an [`ExternTimer`] measured for one extern.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ExternStats {
    pub calls: u64,
    /// Calls that took longer than the budget.
    pub overruns: u64,
    pub worst: Duration,
}

impl ExternTimer {
    /// A timer that counts calls over `budget` as overruns.
    pub fn new(budget: Duration) -> ExternTimer {
        ExternTimer {
            budget,
            stats: Arc::new(Mutex::new(std::collections::BTreeMap::new())),
        }
    }

    /// `f`, timed under `name`.
    pub fn wrap<F>(
        &self,
        name: &str,
        mut f: F,
    ) -> impl FnMut(&[Value]) -> Result<Value, String> + Send + 'static
    where
        F: FnMut(&[Value]) -> Result<Value, String> + Send + 'static,
    {
        let stats = self.stats.clone();
        let budget = self.budget;
        let name = name.to_owned();
        move |args| {
            let t = Instant::now();
            let r = f(args);
            let took = t.elapsed();
            let mut s = stats.lock();
            let e = s.entry(name.clone()).or_default();
            e.calls += 1;
            e.overruns += (took > budget) as u64;
            e.worst = e.worst.max(took);
            r
        }
    }

    /// Measurements so far, by extern name.
    pub fn stats(&self) -> std::collections::BTreeMap<String, ExternStats> {
        self.stats.lock().clone()
    }
}
