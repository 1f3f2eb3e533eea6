//! RPL's time-travel debugger: a recorded run (a record, or a scenario run
//! recorded on the fly) stepped forwards and backwards by source line, by
//! tick and to breakpoints.
//!
//! A run is deterministic, so a position in it is a number, not a state:
//! the tick, and the instructions run before it within that tick
//! ([`Pos`]). Nothing is ever paused for real. To show a position, the
//! [`Session`] re-runs the record up to it with a probe
//! (`rpl_vm::probe`) that pauses there, copies what the debugger shows
//! into a [`Snapshot`], and lets the tick finish; to move, it re-runs the
//! ticks in between with a probe that lists their line stops ([`Stop`])
//! and picks the one the move asks for. Going back is going forward from
//! a checkpoint of the VM to the last stop before the position.
//!
//! - [`position`]: positions and line stops;
//! - [`watch`]: the probe every re-run uses;
//! - [`snapshot`]: what a position shows (threads, frames, locals,
//!   globals, sensors, rules, resources, the tick's events);
//! - [`breakpoints`]: lines, events, behaviours, rules, ticks, conditions;
//! - [`eval`]: expressions over a snapshot's names;
//! - [`session`]: the moves.
#![forbid(unsafe_code)]

pub mod breakpoints;
pub mod eval;
pub mod position;
pub mod session;
pub mod snapshot;
pub mod watch;

pub use breakpoints::{Breakpoint, Breakpoints};
pub use position::{Pos, Stop};
pub use session::{Move, Session, Stopped, Why};
pub use snapshot::Snapshot;

/// Why a debug session cannot do what it was asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DebugError {
    /// The record does not replay on the program: what differs.
    Replay(String),
    /// A breakpoint or an expression that does not read.
    Bad(String),
}

impl std::fmt::Display for DebugError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DebugError::Replay(m) => write!(f, "the record does not replay: {m}"),
            DebugError::Bad(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for DebugError {}
