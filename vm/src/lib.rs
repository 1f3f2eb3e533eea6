//! The RPL virtual machine: the verifier, the linker, and the interpreter
//! whose threads are preemptible green threads.
//!
//! ```
//! use rpl_vm::{verify, Instance, Limits, Linker};
//! use rpl_bytecode::Value;
//!
//! let src = "fn add(a: int, b: int) -> int { return a + b; }";
//! let module = rpl_compiler::compile(src, "add.rpl").unwrap().module;
//! let program = verify(module).unwrap();
//! let mut vm = Instance::new(program, Linker::new(), Limits::default()).unwrap();
//! assert_eq!(vm.call("add", &[Value::Int(2), Value::Int(3)]), Ok(Some(Value::Int(5))));
//! ```
#![no_std]

extern crate alloc;
#[cfg(any(feature = "std", test))]
extern crate std;

mod prelude;
#[allow(unused_imports)]
use crate::prelude::*;

mod fault;
mod instance;
mod interp;
mod limits;
mod link;
pub mod sched;
mod thread;
pub mod typed;
pub mod verify;

pub use fault::{Fault, FaultKind};
pub use instance::{CallError, Instance};
pub use interp::{run, Clock, Effects, Env, Host, Op};
pub use limits::Limits;
pub use link::{ExternFn, LinkError, Linked, Linker};
pub use sched::trace::{Record, State};
pub use sched::{
    AsyncCall, Config, Counters, Memory, TickInputs, TickReport, TickStats, Ticket, Vm,
    LONG_SLICE_STREAK,
};
pub use thread::{Outcome, Thread};
pub use typed::{Behaviour, Event, HostResult, HostType, IntoHostFn, Sensor};
pub use verify::{verify, Rule, Verified, VerifyError};

/// A misuse of the host API: reported to the host, never a panic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HostError {
    NoSuchFunction(u32),
    NoSuchName(String),
    BadArguments {
        func: String,
    },
    NoSuchSensor(u32),
    SensorType {
        sensor: String,
        ty: rpl_bytecode::Type,
    },
    NoSuchEvent(u32),
    EventArguments {
        event: String,
    },
    NoSuchTicket(u64),
    CompletionType {
        ticket: u64,
        ty: rpl_bytecode::Type,
    },
    /// Tick × period no longer fits in virtual time (i64 microseconds).
    TimeOverflow {
        tick: u64,
    },
    /// No sensor, event or behaviour has this name.
    UnknownName {
        kind: &'static str,
        name: String,
    },
    /// A handle asked for a sensor with another Rust type than its own.
    HandleType {
        name: String,
        declared: rpl_bytecode::Type,
        asked: rpl_bytecode::Type,
    },
}

impl core::fmt::Display for HostError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HostError::NoSuchFunction(i) => write!(f, "no function {i}"),
            HostError::NoSuchName(n) => write!(f, "no function named `{n}`"),
            HostError::BadArguments { func } => {
                write!(f, "arguments do not match the parameters of `{func}`")
            }
            HostError::NoSuchSensor(s) => write!(f, "no sensor {s}"),
            HostError::SensorType { sensor, ty } => write!(f, "sensor `{sensor}` takes a {ty}"),
            HostError::NoSuchEvent(e) => write!(f, "no event {e}"),
            HostError::EventArguments { event } => {
                write!(f, "arguments do not match the values of `@{event}`")
            }
            HostError::NoSuchTicket(t) => write!(f, "no async call in flight with ticket {t}"),
            HostError::CompletionType { ticket, ty } => {
                write!(f, "async call {ticket} must complete with a {ty}")
            }
            HostError::UnknownName { kind, name } => {
                write!(f, "the program has no {kind} `{name}`")
            }
            HostError::HandleType {
                name,
                declared,
                asked,
            } => write!(f, "sensor `{name}` is a {declared}, not a {asked}"),
            HostError::TimeOverflow { tick } => write!(
                f,
                "tick {tick}: virtual time no longer fits in 64-bit microseconds"
            ),
        }
    }
}

impl core::error::Error for HostError {}
