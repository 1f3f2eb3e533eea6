//! A fork of a VM: a copy that runs on exactly as the original would (a
//! debugger's checkpoint). Every value is copied with `Forker`, so the
//! fork shares no object that either could write, and its reference
//! counts, charges and meter are the original's.
#[allow(unused_imports)]
use crate::prelude::*;

use super::trace::Body;
use super::Vm;
use crate::interp::{Effects, Op};
use crate::link::{LinkError, Linker};
use crate::thread::Thread;
use rpl_bytecode::value::{Forker, StrMeter};
use rpl_bytecode::Value;

/// The copying of one fork: the values, and the meters they move between.
struct Fork {
    f: Forker,
    from: StrMeter,
    to: StrMeter,
}

impl Fork {
    fn values(&mut self, vs: &mut [Value]) {
        self.f.values(vs);
    }

    /// `t`, a clone of `src`: its registers copied, and `src`'s charge
    /// moved onto the fork's meter (a clone of a charge is none).
    fn thread(&mut self, t: &mut Thread, src: &Thread) {
        self.f.values(&mut t.regs);
        t.charge = src.charge.fork(&self.from, &self.to);
    }

    fn effects(&mut self, e: &mut Effects) {
        for (_, args) in &mut e.emitted {
            self.values(args);
        }
        if let Some((_, args)) = &mut e.fired {
            self.values(args);
        }
        self.ops(&mut e.ops);
    }

    fn ops(&mut self, ops: &mut [Op]) {
        for op in ops {
            if let Op::Join(_, args) | Op::Restart(_, args) = op {
                self.values(args);
            }
        }
    }
}

impl Body {
    /// The values the record carries.
    fn args_mut(&mut self) -> Option<&mut Vec<Value>> {
        match self {
            Body::Event { args, .. }
            | Body::Rule { args, .. }
            | Body::Op { args, .. }
            | Body::Call { args, .. }
            | Body::Emit { args, .. } => Some(args),
            _ => None,
        }
    }
}

impl Vm {
    /// A copy of this VM that runs on exactly as this one would, on the
    /// same inputs, with `linker`'s externs (the host's, which this VM's
    /// cannot be copied from). Call it between ticks.
    ///
    /// # Errors
    /// `linker` lacks an extern the program imports, or has one with
    /// another signature.
    pub fn fork(&self, linker: Linker) -> Result<Vm, LinkError> {
        let inst = self.inst.fork(linker)?;
        let mut k = Fork {
            f: Forker::new(self.inst.meter(), inst.meter()),
            from: self.inst.meter().clone(),
            to: inst.meter().clone(),
        };
        // The program's constants are the fork's too: they stay shared.
        for c in self.inst.program().constants() {
            k.f.keep(c);
        }
        let mut vm = Vm {
            inst,
            config: self.config.clone(),
            tick: self.tick,
            index: self.index.clone(),
            behs: self.behs.clone(),
            arb: self.arb.clone(),
            due: self.due,
            next_join: self.next_join,
            acts: self.acts.clone(),
            held: self.held.clone(),
            check_end: self.check_end.clone(),
            queues: self.queues.clone(),
            timers: self.timers.clone(),
            pending: self.pending.clone(),
            events: self.events.clone(),
            detector_mark: self.detector_mark.clone(),
            sensor_waiters: self.sensor_waiters.clone(),
            sensor_changed: self.sensor_changed.clone(),
            running: self.running,
            out: self.out.clone(),
            counters: self.counters.clone(),
            warnings: self.warnings.clone(),
            scratch: self.scratch.clone(),
            staged: self.staged.clone(),
            checking: self.checking,
        };
        k.values(&mut vm.inst.globals);
        k.values(&mut vm.inst.sensors);
        k.effects(&mut vm.inst.effects);
        for (b, src) in vm.behs.iter_mut().zip(&self.behs) {
            if let (Some(l), Some(s)) = (b.live_mut(), src.live()) {
                k.thread(&mut l.thread, &s.thread);
                k.values(&mut l.args);
                if let Some(v) = &mut l.parked {
                    k.f.value(v);
                }
            }
        }
        vm.held.fork_values(&mut |vs| k.values(vs));
        vm.pending.fork_values(&mut |v| k.f.value(v));
        vm.events.fork_values(&mut |vs| k.values(vs));
        for r in &mut vm.out.records {
            if let Some(args) = r.body.args_mut() {
                k.values(args);
            }
        }
        for c in &mut vm.out.async_calls {
            k.values(&mut c.args);
        }
        let s = &mut vm.scratch;
        k.ops(&mut s.ops);
        for (_, args) in &mut s.effects {
            k.values(args);
        }
        for (_, v) in &mut s.auto {
            k.f.value(v);
        }
        if let (Some(t), Some(src)) = (&mut s.thread, &self.scratch.thread) {
            k.thread(t, src);
        }
        for (t, src) in s.threads.iter_mut().zip(&self.scratch.threads) {
            k.thread(t, src);
        }
        let st = &mut vm.staged;
        for (_, v) in &mut st.sensors {
            k.f.value(v);
        }
        for (_, args) in &mut st.events {
            k.values(args);
        }
        for (_, r) in &mut st.completions {
            if let Ok(v) = r {
                k.f.value(v);
            }
        }
        Ok(vm)
    }
}
