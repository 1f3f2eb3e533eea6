//! An instance: a verified, linked module with its globals, sensors and
//! string memory, able to run threads. The scheduler drives one; tests and
//! benchmarks call functions on one directly.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::interp::{run, Clock, Effects, Env};
use crate::link::{LinkError, Linked, Linker};
use crate::thread::{Outcome, Thread};
use crate::verify::Verified;
use crate::{Fault, HostError, Limits};
use rpl_bytecode::value::StrMeter;
use rpl_bytecode::Value;

/// A running module's state outside its threads.
pub struct Instance {
    program: Verified,
    natives: Vec<rpl_stdlib::NativeFn>,
    pub(crate) host: Linked,
    pub(crate) globals: Vec<Value>,
    pub(crate) sensors: Vec<Value>,
    pub(crate) sites: Vec<bool>,
    pub(crate) effects: Effects,
    pub(crate) clock: Clock,
    pub(crate) limits: Limits,
    meter: StrMeter,
    /// `random()`'s state.
    rng: core::cell::Cell<u64>,
    /// A debugger's probe, if one is set (`crate::probe`).
    pub(crate) probe: Option<Box<dyn crate::probe::Probe>>,
}

/// Why a direct call did not return a value.
#[derive(Clone, Debug, PartialEq)]
pub enum CallError {
    /// No such function, or arguments that do not fit it.
    Host(HostError),
    /// The function faulted.
    Fault(Fault),
    /// The function tried to wait or call an async extern, which a direct
    /// call cannot do.
    Blocked,
}

impl core::fmt::Display for CallError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CallError::Host(e) => e.fmt(f),
            CallError::Fault(e) => e.fmt(f),
            CallError::Blocked => f.write_str(
                "the function waits or calls an async extern, which a direct call cannot do",
            ),
        }
    }
}

impl core::error::Error for CallError {}

impl Instance {
    /// Links `program` against `linker` and sets globals to their initial
    /// values and sensors to their type's zero.
    ///
    /// # Errors
    /// An extern the linker lacks or has with another signature.
    pub fn new(program: Verified, linker: Linker, limits: Limits) -> Result<Instance, LinkError> {
        let host = linker.link(&program)?;
        let m = program.module();
        let globals = m.globals.iter().map(|g| g.init.value(&m.types)).collect();
        let sensors = m
            .sensors
            .iter()
            .map(|s| Value::zero_in(s.ty, &m.types))
            .collect();
        let sites = vec![false; m.sites as usize];
        let meter = StrMeter::with_memory(limits.string_bytes, limits.memory_bytes);
        let natives = program
            .native_ids()
            .iter()
            .map(|id| rpl_stdlib::NATIVES[id.0 as usize].func)
            .collect();
        Ok(Instance {
            program,
            natives,
            host,
            globals,
            sensors,
            sites,
            effects: Effects::default(),
            clock: Clock::default(),
            limits,
            meter,
            rng: core::cell::Cell::new(0),
            probe: None,
        })
    }

    /// Seeds `random()`: the same seed gives the same numbers, in call order.
    pub fn seed(&mut self, seed: u64) {
        self.rng.set(seed);
    }

    /// The program it runs.
    pub fn program(&self) -> &Verified {
        &self.program
    }

    /// Bytes of strings the program has alive.
    pub fn string_bytes(&self) -> usize {
        self.meter.used()
    }

    /// The globals' current values, by index.
    pub fn globals(&self) -> &[Value] {
        &self.globals
    }

    /// The sensors' values as the program sees them.
    pub fn sensors(&self) -> &[Value] {
        &self.sensors
    }

    /// Sets sensor `s` to `v`, checked against its declared type.
    ///
    /// # Errors
    /// No such sensor, or a value of another type.
    pub fn set_sensor(&mut self, s: u32, v: Value) -> Result<(), HostError> {
        let def = self
            .program
            .module()
            .sensors
            .get(s as usize)
            .ok_or(HostError::NoSuchSensor(s))?;
        if !v.fits_in(def.ty, &self.program.module().types) {
            return Err(HostError::SensorType {
                sensor: def.name.clone(),
                ty: def.ty,
            });
        }
        self.sensors[s as usize] = v;
        Ok(())
    }

    /// The `when` edge states, by site.
    pub fn sites(&self) -> &[bool] {
        &self.sites
    }

    /// What the last runs emitted, fired and asked of behaviours.
    pub fn effects(&self) -> &Effects {
        &self.effects
    }

    /// A copy for a fork of its VM (`Vm::fork`), linked with `linker`:
    /// its values are still the original's, for the fork to copy, and its
    /// meter a fork of the original's.
    pub(crate) fn fork(&self, linker: Linker) -> Result<Instance, LinkError> {
        Ok(Instance {
            program: self.program.clone(),
            natives: self.natives.clone(),
            host: linker.link(&self.program)?,
            globals: self.globals.clone(),
            sensors: self.sensors.clone(),
            sites: self.sites.clone(),
            effects: self.effects.clone(),
            clock: self.clock,
            limits: self.limits.clone(),
            meter: self.meter.fork(),
            rng: self.rng.clone(),
            probe: None,
        })
    }

    /// Forgets the effects of the last runs.
    pub fn clear_effects(&mut self) {
        self.effects.clear();
    }

    /// Lines the program logged, oldest first.
    pub fn logs(&self) -> &[String] {
        &self.host.logs
    }

    /// Sets the virtual time the program sees.
    pub fn set_clock(&mut self, clock: Clock) {
        self.clock = clock;
    }

    /// The VM's memory meter: strings and registers.
    pub(crate) fn meter(&self) -> &StrMeter {
        &self.meter
    }

    /// Runs `thread` for at most `fuel` instructions: all it is given, so
    /// an instruction whose work passes `fuel` faults.
    pub fn run(&mut self, thread: &mut Thread, fuel: &mut u64) -> Outcome {
        let most = *fuel;
        self.run_given(thread, fuel, most)
    }

    /// Runs `thread` for at most `fuel` instructions, when it is given at
    /// most `most` at once (a behaviour's slice, the bounded budget): an
    /// instruction whose work fits `most` but not what is left yields
    /// rather than faults, and runs first next time.
    pub fn run_given(&mut self, thread: &mut Thread, fuel: &mut u64, most: u64) -> Outcome {
        self.run_for(thread, fuel, most, None)
    }

    /// [`Instance::run_given`] for `who`: a probe is told who runs
    /// (`None`: a run resumed after a pause).
    pub(crate) fn run_for(
        &mut self,
        thread: &mut Thread,
        fuel: &mut u64,
        most: u64,
        who: Option<crate::probe::Runner>,
    ) -> Outcome {
        let mut env = Env {
            program: &self.program,
            natives: &self.natives,
            globals: &mut self.globals,
            sensors: &self.sensors,
            sites: &mut self.sites,
            host: &mut self.host,
            effects: &mut self.effects,
            limits: &self.limits,
            meter: &self.meter,
            most,
            probe: self.probe.as_deref_mut(),
            enter: who,
            cx: rpl_stdlib::NativeCx {
                tick: self.clock.tick,
                now_us: self.clock.now_us,
                clock_us: self.clock.clock_us,
                period_us: self.clock.period_us,
                instance: 0,
                meter: &self.meter,
                rng: &self.rng,
            },
        };
        run(&mut env, thread, fuel)
    }

    /// Calls function `name` to completion and returns its result.
    ///
    /// # Errors
    /// No such function or wrong arguments, a fault, or a function that
    /// blocks.
    pub fn call(&mut self, name: &str, args: &[Value]) -> Result<Option<Value>, CallError> {
        let f = self
            .program
            .module()
            .func(name)
            .ok_or(CallError::Host(HostError::NoSuchName(name.to_owned())))?;
        let mut t = Thread::new(&self.program, f.0, args).map_err(CallError::Host)?;
        // A direct call is metered like one tick, and not probed (a pause
        // needs the scheduler).
        self.effects.new_tick();
        let mut fuel = u64::MAX;
        let probe = self.probe.take();
        let out = self.run(&mut t, &mut fuel);
        self.probe = probe;
        match out {
            Outcome::Finished(v) => Ok(v),
            Outcome::Faulted(f) => Err(CallError::Fault(f)),
            _ => Err(CallError::Blocked),
        }
    }
}
