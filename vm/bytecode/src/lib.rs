//! The RPL bytecode format, shared by the compiler and the VM.
//!
//! The format belongs to the VM; the compiler depends on it and never on the
//! interpreter. For now this crate holds the value types that signatures in
//! the format (externs, natives, events) are written in.

mod types;

pub use types::Type;
