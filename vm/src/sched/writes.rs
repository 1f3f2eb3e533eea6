//! Sensor writes straight into the VM ([`Vm::write`]), for a host that
//! writes every sensor every tick: a write of the value the sensor holds
//! is one compare and changes nothing, and the others wait for the next
//! tick, which applies them before its own inputs (so those win).
#[allow(unused_imports)]
use crate::prelude::*;

use super::{HostError, TickInputs, Vm};
use rpl_bytecode::ids::SensorId;
use rpl_bytecode::Value;

/// Whether a write of `new` over `held` changes nothing: the same kind
/// and the same bits or text. A record or list goes the whole way, through
/// the tick's type check (an equal one may be of another type).
#[inline]
pub(super) fn same(held: &Value, new: &Value) -> bool {
    match (held, new) {
        (Value::Int(a), Value::Int(b)) => a == b,
        (Value::Float(a), Value::Float(b)) => a.to_bits() == b.to_bits(),
        (Value::Str(a), Value::Str(b)) => a == b,
        _ => false,
    }
}

impl Vm {
    /// Writes sensor `s` for the next tick, as `TickInputs::set` would,
    /// but into the VM: the host keeps no inputs of its own. A write of
    /// the value the sensor holds (and none other staged) costs a compare
    /// and allocates nothing; a later write of the same sensor before the
    /// tick replaces an earlier one. The next [`Vm::tick`] applies the
    /// writes before its own inputs (a sensor in both takes the inputs'
    /// value). A host that records its run reads them with
    /// [`Vm::staged`] before it ticks.
    #[inline]
    pub fn write<T: crate::HostType>(&mut self, s: crate::Sensor<T>, v: T) {
        // The common case, a host writing what the sensor holds with
        // nothing staged: one compare, inline in the host's loop.
        if self.staged.sensors.is_empty()
            && self
                .inst
                .sensors
                .get(s.id.ix())
                .is_some_and(|held| v.is_held(held))
        {
            return;
        }
        self.write_value(s.id, v.into_value());
    }

    /// A write that may change the sensor (out of line: the rare case).
    #[inline(never)]
    fn write_value(&mut self, s: SensorId, v: Value) {
        if let Some(slot) = self.staged.sensors.iter_mut().find(|(x, _)| *x == s) {
            slot.1 = v;
            return;
        }
        if self
            .inst
            .sensors
            .get(s.ix())
            .is_some_and(|held| same(held, &v))
        {
            return;
        }
        self.staged.sensors.push((s, v));
        // The next tick is not one of a run of idle ones: `Vm::tick`'s
        // fast path must not take it.
        self.out.idle = false;
    }

    /// The writes [`Vm::write`] staged for the next tick.
    pub fn staged(&self) -> &TickInputs {
        &self.staged
    }

    /// A tick with staged writes: they and `inputs` as one set of inputs
    /// (the writes' own buffer when there are no inputs, so nothing is
    /// allocated; a copy when there are). A refused tick keeps the writes
    /// staged.
    #[cold]
    #[inline(never)]
    pub(super) fn tick_staged(&mut self, inputs: &TickInputs) -> Result<(), HostError> {
        if inputs.is_empty() {
            // The usual case: the writes are the tick's only inputs.
            let all = core::mem::take(&mut self.staged);
            let r = self.tick_other(&all);
            self.staged = all;
            if r.is_ok() {
                self.staged.clear();
            }
            return r;
        }
        // Writes and inputs both (rare): one set of inputs, the writes
        // first. The writes are out of `staged` while the tick runs.
        let staged = core::mem::take(&mut self.staged);
        let mut all = staged.clone();
        all.sensors.extend(inputs.sensors.iter().cloned());
        all.events.extend(inputs.events.iter().cloned());
        all.completions.extend(inputs.completions.iter().cloned());
        let r = self.tick_other(&all);
        self.staged = staged;
        if r.is_ok() {
            self.staged.clear();
        }
        r
    }
}
