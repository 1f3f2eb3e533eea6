//! The RPL bytecode format, shared by the compiler and the VM.
//!
//! The format belongs to the VM; the compiler depends on this crate and
//! never on the interpreter. It holds the value types, the instruction table
//! ([`for_each_op!`]), the module tables, the binary encoding with its
//! header and checksum, and the disassembler. `spec/bytecode.md` is its
//! written form.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

extern crate alloc;

#[doc(hidden)]
pub mod prelude;

pub mod asm;
pub mod bound;
mod crc;
pub mod decode;
pub mod disasm;
pub mod duration;
pub mod encode;
pub mod flow;
pub mod ids;
pub mod instr;
pub mod limits;
pub mod module;
pub mod ops;
mod types;
pub mod value;
pub mod work;

pub use decode::{decode, decode_with, DecodeError, DecodeErrorKind, DecodeLimits};
pub use encode::encode;
pub use instr::Instr;
pub use module::Module;
pub use types::{map_types, type_name, Type, TypeDef, MAX_FIELDS};
pub use value::{Agg, Charge, Str, StrMeter, Value, REGISTER_BYTES};
