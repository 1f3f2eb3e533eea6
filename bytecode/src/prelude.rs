//! What `std`'s prelude would give: the `no_std` + `alloc` crates
//! (bytecode, stdlib, vm) share this one, as `crate::prelude`.
#![allow(unused_imports)]

pub use alloc::borrow::ToOwned;
pub use alloc::boxed::Box;
pub use alloc::string::{String, ToString};
pub use alloc::vec::Vec;
pub use alloc::{format, vec};
