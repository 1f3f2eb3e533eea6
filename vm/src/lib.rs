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
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

extern crate alloc;

use crate::prelude::*;
use rpl_bytecode::prelude;

mod fault;
mod instance;
mod interp;
mod limits;
mod link;
mod lists;
mod maps;
pub mod probe;
pub mod sched;
pub mod shape;
mod thread;
pub mod typed;
pub mod verify;

#[doc(hidden)]
pub use alloc::vec as __vec;
pub use fault::{Fault, FaultKind};
pub use instance::{CallError, Instance};
pub use interp::{Clock, Effects, Op};
pub use limits::{Limits, MAX_FUEL, MAX_LIMITS};
pub use link::{LinkError, Linker};
pub use rpl_bytecode::ids::{
    BehId, EventId, ExternId, FuncId, GlobalId, ResourceId, RuleId, SensorId,
};
#[doc(hidden)]
pub use rpl_bytecode::Value as __Value;
pub use sched::trace::{Record, State};
pub use sched::{
    AsyncCall, Config, Counters, Input, Memory, TickInputs, TickReport, TickStats, Ticket, Trace,
    Vm, LONG_SLICE_STREAK,
};
pub use shape::{RecordShape, Shape};
pub use thread::{Outcome, Thread};
pub use typed::ExternFn;
pub use typed::{
    AsyncExtern, Behaviour, Event, Global, HostArgs, HostResult, HostType, IntoHostFn, Sensor,
};
pub use verify::{verify, Rule, Verified, VerifyError};

/// A misuse of the host API: reported to the host, never a panic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HostError {
    /// No function with this index.
    NoSuchFunction(u32),
    /// No function with this name.
    NoSuchName(String),
    /// Arguments that do not match a function's parameters.
    BadArguments {
        /// The function.
        func: String,
    },
    /// No sensor with this index.
    NoSuchSensor(u32),
    /// A sensor value of another type than the sensor's.
    SensorType {
        /// The sensor.
        sensor: String,
        /// Its type.
        ty: rpl_bytecode::Type,
    },
    /// No event with this index.
    NoSuchEvent(u32),
    /// Injected values that do not match the event's.
    EventArguments {
        /// The event.
        event: String,
    },
    /// A completion for a ticket never issued.
    NoSuchTicket(u64),
    /// A completion of another type than the extern returns.
    CompletionType {
        /// The async call.
        ticket: u64,
        /// The extern's return type.
        ty: rpl_bytecode::Type,
    },
    /// Tick × period no longer fits in virtual time (i64 microseconds).
    TimeOverflow {
        /// The tick that would not fit.
        tick: u64,
    },
    /// No sensor, event or behaviour has this name.
    UnknownName {
        /// `"sensor"`, `"event"` or `"behaviour"`.
        kind: &'static str,
        /// The name asked for.
        name: String,
    },
    /// A handle asked for a sensor or a global with another Rust type
    /// than its own.
    HandleType {
        /// `"sensor"` or `"global"`.
        kind: &'static str,
        /// Its name.
        name: String,
        /// Its RPL type, as RPL writes it.
        declared: String,
        /// Why the Rust type asked for does not stand for it.
        asked: String,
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
                kind,
                name,
                declared,
                asked,
            } => write!(f, "{kind} `{name}` is a {declared}: {asked}"),
            HostError::TimeOverflow { tick } => write!(
                f,
                "tick {tick}: virtual time no longer fits in 64-bit microseconds"
            ),
        }
    }
}

impl core::error::Error for HostError {}
