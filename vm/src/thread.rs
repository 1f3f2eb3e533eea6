//! Green threads: each behaviour instance (and each detector, hook or
//! handler run) is a [`Thread`] with its own frames and registers. Frames
//! are plain data, not Rust recursion, so a thread can stop after any
//! instruction and continue exactly there.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::verify::Verified;
use rpl_bytecode::{Charge, StrMeter, Value, REGISTER_BYTES};

/// One activation record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Frame {
    pub func: u32,
    /// The next instruction to execute.
    pub pc: u32,
    /// The frame's register 0, as an index into the thread's registers.
    pub base: u32,
}

/// A thread of RPL code.
#[derive(Clone, Debug)]
pub struct Thread {
    /// The registers: the first `live` are in use and charged; past them,
    /// up to the top frame's window (see `interp::frame`), slack ints.
    pub(crate) regs: Vec<Value>,
    /// Registers in use: what the meter is charged for.
    pub(crate) live: usize,
    pub(crate) frames: Vec<Frame>,
    /// Where the result of the async call in flight goes.
    pub(crate) async_dst: Option<u32>,
    /// For a call with a deadline (`within`): the register that says
    /// whether it completed in time.
    pub(crate) async_flag: Option<u32>,
    /// The registers' bytes charged to a VM's memory meter.
    pub(crate) charge: Charge,
    /// The program it was made for (`Verified::id`): its frames index that
    /// program's functions, so it runs on no other.
    pub(crate) program: usize,
    /// The instance of the behaviour it runs the body or a hook of
    /// (`instance()`); 0 otherwise.
    pub(crate) instance: u16,
    /// A probe paused the thread before its next instruction, and has
    /// been asked about it.
    pub(crate) stepped: bool,
}

/// Why [`crate::run`] returned.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The outermost function returned (with its value, if it has one).
    Finished(Option<Value>),
    /// `wait d`: block for this many microseconds of virtual time.
    Wait(i64),
    /// `wait until`: block until the next tick, then re-check.
    WaitTick,
    /// `wait until` on one sensor: block until a tick's inputs change
    /// sensor `0`, then re-check (nothing else the condition reads can
    /// change meanwhile).
    WaitSensor(u32),
    /// An async extern call: the host gets `args` and later completes the
    /// call with [`Thread::complete_async`].
    Async {
        /// The extern, by index.
        ext: u32,
        /// Its arguments.
        args: Vec<Value>,
        /// For `call within d`: the deadline, in microseconds from now. When
        /// it passes first, the host cancels the call and the thread goes
        /// on with [`Thread::time_out_async`].
        within_us: Option<i64>,
    },
    /// The fuel ran out; the thread continues where it stopped.
    OutOfFuel,
    /// A probe asked to pause before the next instruction
    /// (`crate::probe`): the thread continues where it stopped, and the
    /// probe is not asked about that instruction again.
    Paused,
    /// The thread faulted and cannot continue.
    Faulted(crate::Fault),
}

impl Thread {
    /// A thread with nothing to run (see [`Thread::reset`]).
    pub fn empty() -> Thread {
        Thread {
            regs: Vec::new(),
            live: 0,
            frames: Vec::new(),
            async_dst: None,
            async_flag: None,
            charge: Charge::default(),
            program: 0,
            instance: 0,
            stepped: false,
        }
    }

    /// A thread that will run function `func` of `program` on `args`.
    ///
    /// # Errors
    /// `args` do not match the function's parameters (host API misuse).
    pub fn new(program: &Verified, func: u32, args: &[Value]) -> Result<Thread, crate::HostError> {
        let mut t = Thread::empty();
        t.reset(program, func, args)?;
        Ok(t)
    }

    /// Turns this thread into a fresh one for `func` on `args`, keeping its
    /// buffers, so that running bounded code allocates nothing.
    ///
    /// # Errors
    /// As [`Thread::new`].
    pub fn reset(
        &mut self,
        program: &Verified,
        func: u32,
        args: &[Value],
    ) -> Result<(), crate::HostError> {
        let m = program.module();
        let f = m
            .funcs
            .get(func as usize)
            .ok_or(crate::HostError::NoSuchFunction(func))?;
        if args.len() != f.params.len()
            || !args
                .iter()
                .zip(&f.params)
                .all(|(a, t)| a.fits_in(*t, &m.types))
        {
            return Err(crate::HostError::BadArguments {
                func: f.name.clone(),
            });
        }
        // The registers the last run used go back to ints (releasing what
        // they held); past them the window is ints already. The window
        // stays, so a bounded run neither drops nor refills it.
        let used = self.live.min(self.regs.len());
        for r in &mut self.regs[..used] {
            *r = Value::Int(0);
        }
        let need = (f.regs.max(1) as usize).max(args.len());
        if self.regs.len() < need {
            self.regs.resize(need, Value::Int(0));
        }
        for (r, a) in self.regs.iter_mut().zip(args) {
            *r = a.clone();
        }
        self.live = need;
        self.frames.clear();
        self.frames.push(Frame {
            func,
            pc: 0,
            base: 0,
        });
        self.async_dst = None;
        self.async_flag = None;
        self.program = program.id();
        self.instance = 0;
        self.stepped = false;
        Ok(())
    }

    /// Makes it the thread of instance `k` of its behaviour (after
    /// [`Thread::reset`], which makes it 0).
    pub(crate) fn set_instance(&mut self, k: u16) {
        self.instance = k;
    }

    /// Drops the registers above the current frame, which a deep call left
    /// behind (they keep their values, strings included, alive), and gives
    /// back their memory when it is much more than the frame needs. The
    /// scheduler calls it when a behaviour blocks.
    pub fn trim(&mut self, program: &Verified, meter: &StrMeter) {
        let need = self.frames.last().map_or(0, |f| {
            let regs = program
                .module()
                .funcs
                .get(f.func as usize)
                .map_or(0, |x| x.regs as usize);
            f.base as usize + regs
        });
        // The register an async result goes to must stay.
        let need = need
            .max(self.async_dst.map_or(0, |d| d as usize + 1))
            .max(self.async_flag.map_or(0, |d| d as usize + 1));
        // Registers past `need` that a deeper call wrote go (and with
        // them the values they kept alive); the slack of ints stays.
        if self.live > need {
            let keep = self.regs.len().min(need);
            self.regs.truncate(keep);
            self.live = keep;
        }
        if self.regs.capacity() > 2 * need + 1024 {
            self.regs.shrink_to(need);
        }
        if self.frames.capacity() > 2 * self.frames.len() + 64 {
            self.frames.shrink_to(self.frames.len());
        }
        // Shrinking always fits.
        self.charge.set(meter, self.live * REGISTER_BYTES);
    }

    /// Gives back the window's slack and spare capacity, for a thread
    /// that will not run for a while (a long `wait`): a waiting behaviour
    /// then holds only the registers it uses. The next run widens the
    /// window again (`interp::frame`), one allocation per long wait.
    pub(crate) fn park(&mut self) {
        self.regs.truncate(self.live);
        self.regs.shrink_to_fit();
        self.frames.shrink_to_fit();
    }

    /// Registers the thread holds.
    pub fn registers(&self) -> usize {
        self.live
    }

    /// Whether the thread has no code left to run.
    pub fn is_done(&self) -> bool {
        self.frames.is_empty()
    }

    /// Whether an async call is waiting for its result.
    pub fn awaiting_async(&self) -> bool {
        self.async_dst.is_some()
    }

    /// Completes the async call in flight with `value`. The value's type is
    /// the caller's to check against the extern's signature.
    pub fn complete_async(&mut self, value: Value) {
        self.finish_async(value, true);
    }

    /// Ends the async call in flight at its deadline (`within`): its result
    /// register gets `zero` (the result type's zero value) and its flag 0.
    pub fn time_out_async(&mut self, zero: Value) {
        self.finish_async(zero, false);
    }

    fn finish_async(&mut self, value: Value, in_time: bool) {
        if let Some(d) = self.async_dst.take() {
            if let Some(r) = self.regs.get_mut(d as usize) {
                *r = value;
            }
        }
        if let Some(f) = self.async_flag.take() {
            if let Some(r) = self.regs.get_mut(f as usize) {
                *r = Value::Int(in_time as i64);
            }
        }
    }

    /// Where the thread stands: the top frame's function and saved pc
    /// (one past the instruction it last ran, or blocks on).
    pub fn at(&self) -> Option<(u32, u32)> {
        self.frames.last().map(|f| (f.func, f.pc))
    }

    /// The depth of calls.
    pub fn depth(&self) -> usize {
        self.frames.len()
    }
}
