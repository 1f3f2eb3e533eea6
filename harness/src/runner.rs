//! Runs a program on a scenario: the scenario stands in for the robot,
//! giving sensor values, injected events, and what externs return and how
//! long async ones take.

use crate::scenario::{Action, Scenario};
use rpl_bytecode::ids::ExternId;
use rpl_bytecode::Value;
use rpl_vm::{Config, LinkError, Linker, TickInputs, TickReport, Verified, Vm};
use std::collections::BTreeMap;

/// A VM driven by a scenario.
pub struct Runner {
    /// The VM the scenario drives.
    pub vm: Vm,
    scenario: Scenario,
    inputs: TickInputs,
    next_at: usize,
    /// Async completions due, by tick.
    due: BTreeMap<u64, Vec<(u64, Outcome)>>,
    /// Calls whose behaviour is held: ticks they still take, and result.
    /// Their `takes` clock stops, as a `wait` does.
    paused: BTreeMap<u64, (u64, Outcome)>,
    /// Calls made so far to each scripted async extern.
    async_calls: BTreeMap<ExternId, usize>,
    ticks: u64,
    /// Inputs the VM refused (never expected: see [`Runner::step`]).
    pub errors: Vec<String>,
    /// Results of scripted sync externs this tick, in call order.
    sync_results: std::sync::Arc<std::sync::Mutex<Vec<(ExternId, Outcome)>>>,
    /// The inputs of the last tick, as given to the VM (for recording).
    pub last_inputs: TickInputs,
    /// Which externs the scenario scripts: (sync, async) indices.
    pub scripted: (Vec<ExternId>, Vec<ExternId>),
}

/// What an extern call gave: its result, or the message it failed with.
pub type Outcome = Result<Value, String>;

impl Runner {
    /// Links `program` with the scenario's externs (externs it does not
    /// script return their type's zero value) and prepares tick 0.
    ///
    /// # Errors
    /// Linking failed (it cannot, with every missing extern allowed, unless
    /// the scenario disagrees with the program).
    pub fn new(
        program: Verified,
        scenario: Scenario,
        mut config: Config,
    ) -> Result<Runner, LinkError> {
        let module = program.module().clone();
        let mut linker = Linker::new();
        linker.allow_missing = true;
        let sync_results = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let mut scripted = (Vec::new(), Vec::new());
        for (&x, script) in &scenario.externs {
            // A scenario parsed for another program names externs this one
            // does not have (the fields are public).
            let Some(def) = module.externs.get(x.ix()) else {
                return Err(LinkError::Missing {
                    name: format!("extern #{}", x.0),
                    signature: "a scenario made for another program scripts it".into(),
                });
            };
            if def.is_async {
                linker.async_func(&def.name, &def.params, def.ret);
                scripted.1.push(x);
            } else {
                let script = script.clone();
                let zero = Value::zero_in(def.ret, &module.types);
                let mut n = 0usize;
                let log = sync_results.clone();
                linker.func(&def.name, &def.params, def.ret, move |args| {
                    let r = script.answer(n, args, zero.clone()).result;
                    n += 1;
                    if let Ok(mut l) = log.lock() {
                        l.push((x, r.clone()));
                    }
                    r
                });
                scripted.0.push(x);
            }
        }
        config.period_us = scenario.period_us;
        config.start_us = scenario.start_us;
        config.seed = scenario.seed;
        scenario.limits.apply(&mut config);
        let vm = Vm::new(program, linker, config)?;
        let mut inputs = TickInputs::default();
        inputs.sensors.extend(scenario.sensors.iter().cloned());
        let ticks = scenario.ticks();
        Ok(Runner {
            vm,
            scenario,
            inputs,
            next_at: 0,
            due: BTreeMap::new(),
            paused: BTreeMap::new(),
            async_calls: BTreeMap::new(),
            ticks,
            errors: Vec::new(),
            sync_results,
            last_inputs: TickInputs::default(),
            scripted,
        })
    }

    /// The results scripted sync externs returned in the last tick, in
    /// call order.
    pub fn sync_results(&self) -> Vec<(ExternId, Outcome)> {
        self.sync_results
            .lock()
            .map(|l| l.clone())
            .unwrap_or_default()
    }

    /// The ticks the scenario asks for.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The scenario the runner plays.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Runs `n` ticks instead of the scenario's own count.
    pub fn set_ticks(&mut self, n: u64) {
        self.ticks = n;
    }

    /// Takes ticket `t`'s completion out of the schedule: its tick and
    /// value.
    fn take_due(&mut self, t: u64) -> Option<(u64, Outcome)> {
        let (&at, list) = self
            .due
            .iter_mut()
            .find(|(_, l)| l.iter().any(|x| x.0 == t))?;
        let i = list.iter().position(|x| x.0 == t)?;
        let (_, v) = list.remove(i);
        if list.is_empty() {
            self.due.remove(&at);
        }
        Some((at, v))
    }

    /// The first tick, from the next one on, at which the scenario gives
    /// the VM something: a timed change, a ramp's value, an async call's
    /// completion (the initial sensor values, at tick 0).
    pub fn next_input_tick(&self) -> u64 {
        let now = self.vm.tick_number();
        if !self.inputs.is_empty() {
            return now;
        }
        let period = self.scenario.period_us.max(1);
        // The first tick at or after time `us` (timed changes apply there).
        let tick_of = |us: i64| {
            if us <= 0 {
                0
            } else {
                (us as u64).div_ceil(period as u64)
            }
        };
        let mut next = u64::MAX;
        if let Some((at, _)) = self.scenario.at.get(self.next_at) {
            next = next.min(tick_of(*at));
        }
        let t = (now as i64).saturating_mul(period);
        for r in &self.scenario.ramps {
            if t >= r.start_us {
                // A ramp gives its value on every tick up to the first past
                // its end (and on tick 0).
                if t <= r.end_us || now == 0 || t - period <= r.end_us {
                    return now;
                }
            } else {
                next = next.min(tick_of(r.start_us));
            }
        }
        if let Some((&k, _)) = self.due.first_key_value() {
            next = next.min(k);
        }
        next.max(now)
    }

    /// Jumps to `tick` over the ticks where neither the scenario nor the
    /// VM has anything to do (see [`Vm::advance_to`]): the run is the same
    /// as running them one by one, and so is its trace. Returns the tick
    /// reached, the next to run.
    pub fn advance_to(&mut self, tick: u64) -> u64 {
        let to = tick.min(self.next_input_tick());
        let from = self.vm.tick_number();
        let reached = self.vm.advance_to(to);
        if reached > from {
            self.last_inputs.clear();
            if let Ok(mut l) = self.sync_results.lock() {
                l.clear();
            }
        }
        reached
    }

    /// Runs one tick with the scenario's inputs for it.
    pub fn step(&mut self) -> TickReport<'_> {
        let tick = self.vm.tick_number();
        let period = self.scenario.period_us;
        // The scenario's length was checked to fit; past it, time saturates
        // instead of wrapping (the VM refuses such a tick).
        let t = (tick as i64).saturating_mul(period);
        // Timed changes apply before the first tick at or after their time.
        while let Some((at, action)) = self.scenario.at.get(self.next_at) {
            if *at > t {
                break;
            }
            match action {
                Action::Set(values) => self.inputs.sensors.extend(values.iter().cloned()),
                Action::Emit(e, args) => self.inputs.events.push((*e, args.clone())),
            }
            self.next_at += 1;
        }
        for r in &self.scenario.ramps {
            if t >= r.start_us && (t <= r.end_us || tick == 0 || t - period <= r.end_us) {
                let span = (r.end_us - r.start_us).max(1) as f64;
                let f = ((t - r.start_us) as f64 / span).clamp(0.0, 1.0);
                self.inputs
                    .sensors
                    .push((r.sensor, Value::Float(r.from + (r.to - r.from) * f)));
            }
        }
        if let Some(done) = self.due.remove(&tick) {
            self.inputs.completions.extend(done);
        }
        let inputs = std::mem::take(&mut self.inputs);
        if let Ok(mut l) = self.sync_results.lock() {
            l.clear();
        }
        // The scenario's inputs were checked against the program when it
        // was parsed, so the VM accepts them; if it ever did not, the tick
        // is reported as an error rather than a crash.
        let (calls, cancelled, paused, resumed) = match self.vm.tick(&inputs) {
            Ok(report) => (
                report.async_calls.to_vec(),
                report.cancelled.to_vec(),
                report.paused.to_vec(),
                report.resumed.to_vec(),
            ),
            Err(e) => {
                self.errors.push(format!("tick {tick}: {e}"));
                Default::default()
            }
        };
        // The tick's inputs become the last inputs, and the last tick's
        // buffers (emptied) the next one's: swapped, not copied.
        self.inputs = std::mem::replace(&mut self.last_inputs, inputs);
        self.inputs.clear();
        for call in &calls {
            let script = &self.scenario.externs[&call.ext];
            let n = self.async_calls.entry(call.ext).or_insert(0);
            let ret = self.vm.module().externs[call.ext.ix()].ret;
            let zero = Value::zero_in(ret, &self.vm.module().types);
            let answer = script.answer(*n, &call.args, zero);
            *n += 1;
            let ticks = (answer.takes_us.max(0) as u64)
                .div_ceil(period as u64)
                .max(1);
            self.due
                .entry(tick + ticks)
                .or_default()
                .push((call.ticket, answer.result));
        }
        for t in &cancelled {
            for list in self.due.values_mut() {
                list.retain(|(ticket, _)| ticket != t);
            }
            self.paused.remove(t);
        }
        for &t in &paused {
            if let Some((at, v)) = self.take_due(t) {
                self.paused.insert(t, (at.saturating_sub(tick), v));
            }
        }
        for t in &resumed {
            if let Some((left, v)) = self.paused.remove(t) {
                self.due
                    .entry(tick + left.max(1))
                    .or_default()
                    .push((*t, v));
            }
        }
        // Borrow again for the caller (the report above borrowed the VM).
        self.vm.last_report()
    }
}
