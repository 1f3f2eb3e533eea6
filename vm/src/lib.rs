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

mod fault;
mod instance;
mod interp;
mod limits;
mod link;
mod thread;
pub mod verify;

pub use fault::{Fault, FaultKind};
pub use instance::{CallError, Instance};
pub use interp::{run, Clock, Effects, Env, Host, Op};
pub use limits::Limits;
pub use link::{ExternFn, LinkError, Linked, Linker};
pub use thread::{Outcome, Thread};
pub use verify::{verify, Rule, Verified, VerifyError};

/// A misuse of the host API: reported to the host, never a panic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HostError {
    NoSuchFunction(u32),
    NoSuchName(String),
    BadArguments { func: String },
}

impl std::fmt::Display for HostError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HostError::NoSuchFunction(i) => write!(f, "no function {i}"),
            HostError::NoSuchName(n) => write!(f, "no function named `{n}`"),
            HostError::BadArguments { func } => {
                write!(f, "arguments do not match the parameters of `{func}`")
            }
        }
    }
}

impl std::error::Error for HostError {}
