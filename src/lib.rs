//! RPL: a robot programming language based on reactive agents.
//!
//! This facade crate is the embedding API. In five minutes:
//!
//! 1. [`compile`] source (or [`load`] a `.rplc` file) into a [`Module`], and
//!    [`verify`] it: only a [`Verified`] module runs.
//! 2. Provide the program's externs with a [`Linker`]: sync ones as
//!    closures, async ones (long robot actions) as declarations whose calls
//!    come back to you as tickets.
//! 3. Build a [`Vm`] with a [`Config`] (period, start time, slice, budget,
//!    limits).
//! 4. Either step it from your own control loop with [`Vm::tick`], giving
//!    the tick's [`TickInputs`] and reading its [`TickReport`], or hand it
//!    to [`runtime::Runtime::spawn`], which ticks it on its own thread at a
//!    fixed period and talks over channels.
//!
//! ```
//! use rpl::{Config, Linker, TickInputs, Type, Value, Vm};
//!
//! let src = r#"
//!     sensor button: bool;
//!     extern fn beep(times: int);
//!     @Pressed [button] { when button { fire(); } }
//!     $Greet { beep(2); }
//!     #@Pressed { join $Greet; }
//! "#;
//! let program = rpl::verify(rpl::compile(src, "greet.rpl").unwrap().module).unwrap();
//! let mut linker = Linker::new();
//! linker.func("beep", &[Type::Int], Type::Unit, |args| {
//!     assert_eq!(args, [Value::Int(2)]);
//!     Ok(Value::Int(0))
//! });
//! let mut vm = Vm::new(program, linker, Config::default()).unwrap();
//! let m = vm.module().clone();
//! let button = m.sensors.iter().position(|s| s.name == "button").unwrap() as u32;
//!
//! vm.tick(&TickInputs::default()).unwrap();                      // tick 0: nothing pressed
//! let pressed = TickInputs { sensors: vec![(button, Value::Int(1))], ..TickInputs::default() };
//! let report = vm.tick(&pressed).unwrap();                       // tick 1: pressed
//! let lines: Vec<String> = report.records.iter().map(|r| r.to_json(&m)).collect();
//! assert!(lines[0].contains(r#""kind":"event","event":"Pressed""#));
//! assert!(lines.iter().any(|l| l.contains(r#""fn":"beep""#)), "the behaviour ran in the same tick");
//! ```
//!
//! On its own thread (inputs from anywhere, nothing lost at shutdown):
//!
//! ```
//! use rpl::runtime::{Input, Runtime};
//! use std::time::Duration;
//! # let program = rpl::verify(rpl::compile("sensor level: float;", "x.rpl").unwrap().module).unwrap();
//! # let vm = rpl::Vm::new(program, rpl::Linker::new(), rpl::Config::default()).unwrap();
//! let rt = Runtime::spawn(vm, Duration::from_millis(10));
//! rt.inputs().send(Input::Sensor(0, rpl::Value::Float(0.5)));
//! let (vm, stats) = rt.shutdown();
//! assert_eq!(vm.unwrap().sensor(0), Some(&rpl::Value::Float(0.5)));
//! assert!(stats.ticks >= 1);
//! ```

pub mod record;
pub mod runner;
pub mod runtime;
pub mod scenario;
pub mod timeline;

pub use rpl_bytecode::{decode as load, encode, Module, Type, Value};
pub use rpl_compiler::{
    check, compile, Analysis, Checked, Code, Compiled, Diagnostic, Severity, Span,
};
pub use rpl_vm::{
    verify, CallError, Fault, FaultKind, Instance, Limits, LinkError, Linker, Verified, VerifyError,
};

pub use rpl_vm::sched::trace;
pub use rpl_vm::{AsyncCall, Config, HostError, State, TickInputs, TickReport, Ticket, Vm};

/// The compiler crate, for tools that need the tree or the lexer.
pub use rpl_compiler as compiler;
