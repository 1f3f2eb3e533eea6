//! RPL: a robot programming language based on reactive agents.
//!
//! This crate is the embedding API. In five minutes:
//!
//! 1. [`from_source`] compiles and verifies a program (or [`from_bytecode`]
//!    loads a `.rplc` file): only a [`Verified`] program runs.
//! 2. A [`Linker`] provides the program's externs: sync ones as typed
//!    closures ([`Linker::func_wrap`]: the RPL signature comes from the
//!    closure's types), async ones (long robot actions) as declarations
//!    whose calls come back to you as tickets. [`Linker::context`] gives
//!    every host function `&mut` your own state.
//! 3. A [`Vm`] is built from both with a [`Config`] (period, start time,
//!    slice, budget, limits). Names resolve once into typed handles:
//!    [`Vm::sensor`], [`Vm::event`], [`Vm::behaviour`].
//! 4. Either step it from your own control loop with [`Vm::tick`], giving
//!    the tick's [`TickInputs`] and reading its [`TickReport`], or hand it
//!    to [`runtime::Runtime::spawn`], which ticks it on its own thread.
//!
//! Every refusal is an [`Error`], so `?` works throughout.
//!
//! ```
//! use rpl::{Config, Linker, TickInputs, Vm};
//!
//! #[derive(Default)]
//! struct Robot { beeps: i64 }
//!
//! let src = r#"
//!     sensor button: bool;
//!     extern fn beep(times: int);
//!     @Pressed [button] { when button { fire(); } }
//!     $Greet { beep(2); }
//!     #@Pressed { join $Greet; }
//! "#;
//! let program = rpl::from_source(src, "greet.rpl")?;
//! let mut linker = Linker::new();
//! linker
//!     .context(Robot::default())
//!     .func_wrap("beep", |r: &mut Robot, times: i64| r.beeps += times);
//! let mut vm = Vm::new(program, linker, Config::default())?;
//! let button = vm.sensor::<bool>("button")?;
//! let m = vm.module().clone();
//!
//! vm.tick(&TickInputs::default())?;                              // tick 0: nothing pressed
//! let report = vm.tick(TickInputs::default().set(button, true))?; // tick 1: pressed
//! let lines: Vec<String> = report.records.iter().map(|r| r.to_json(&m)).collect();
//! assert!(lines[0].contains(r#""kind":"event","event":"Pressed""#));
//! assert!(lines.iter().any(|l| l.contains(r#""fn":"beep""#)), "the behaviour ran in the same tick");
//! assert_eq!(vm.context::<Robot>().map(|r| r.beeps), Some(2));
//! # Ok::<(), rpl::Error>(())
//! ```
//!
//! On its own thread (inputs from anywhere, nothing accepted is lost at
//! shutdown):
//!
//! ```
//! use rpl::runtime::{Input, Runtime};
//! # let program = rpl::from_source("sensor level: float;", "x.rpl")?;
//! # let vm = rpl::Vm::new(program, rpl::Linker::new(), rpl::Config::default())?;
//! let level = vm.sensor::<f64>("level")?;
//! let rt = Runtime::builder(vm)
//!     .initial(Input::Sensor(level.id(), rpl::Value::Float(1.0))) // seen by tick 0
//!     .spawn()?;
//! rt.inputs().send(Input::Sensor(level.id(), rpl::Value::Float(0.5)))?;
//! let done = rt.shutdown();
//! assert_eq!(done.vm.and_then(|vm| vm.read(level)), Some(0.5));
//! assert!(done.stats.ticks >= 1);
//! # Ok::<(), rpl::Error>(())
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

#[cfg(all(doctest, feature = "compiler"))]
#[doc = include_str!("../../README.md")]
struct ReadmeDoctests;

#[cfg(all(doctest, feature = "compiler"))]
#[doc = include_str!("../../docs/embedding.md")]
struct EmbeddingDoctests;

mod error;
pub mod runtime;

pub use rpl_bytecode::{decode as load, encode, Agg, Module, Str, Type, TypeDef, Value};
#[cfg(feature = "compiler")]
pub use rpl_compiler::{
    check, compile, Analysis, Checked, Code, Compiled, Diagnostic, Severity, Span,
};
pub use rpl_vm::{
    verify, CallError, Fault, FaultKind, Instance, Limits, LinkError, Linker, Verified, VerifyError,
};

#[cfg(feature = "compiler")]
pub use error::from_source;
pub use error::{from_bytecode, Error};
pub use rpl_bytecode::ids::{
    BehId, EventId, ExternId, FuncId, GlobalId, ResourceId, RuleId, SensorId,
};
pub use rpl_vm::sched::trace;
pub use rpl_vm::typed::{
    AsyncExtern, Behaviour, Event, Global, HostArgs, HostResult, HostType, IntoHostFn, Sensor,
};
pub use rpl_vm::{record, RecordShape, Shape};
pub use rpl_vm::{
    AsyncCall, Config, Counters, HostError, Memory, Record, State, TickInputs, TickReport,
    TickStats, Ticket, Trace, Vm,
};

/// The compiler crate, for tools that need the tree or the lexer.
#[cfg(feature = "compiler")]
pub use rpl_compiler as compiler;
