//! The RPL standard library.
//!
//! Natives are registered in one table of (name, signature) rows
//! ([`NATIVES`]); the compiler resolves and type-checks calls against it and
//! the VM (a later crate) dispatches on the row's index. Names may be
//! overloaded on their parameter types (`abs(int)`, `abs(float)`).
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

extern crate alloc;
#[cfg(any(feature = "std", test))]
extern crate std;

#[allow(unused_imports)]
use crate::prelude::*;
use rpl_bytecode::prelude;

mod fixed;
pub mod natives;
mod registry;

pub use natives::{NativeCx, NativeFault, NativeFn};
pub use registry::{
    constant, lookup, overloads, text_of, Inline, NativeId, NativeSig, Params, Role, CONSTANTS,
    NATIVES,
};
