//! One error type for an embedder: every way the embedding API can refuse,
//! so that `?` works from source to a running VM.

use std::fmt;

/// Anything the embedding API refuses, with the cause's own message.
#[derive(Debug)]
pub enum Error {
    /// The source has errors (every diagnostic, warnings included).
    #[cfg(feature = "compiler")]
    Compile {
        /// The name the source was given.
        source_name: String,
        /// Every diagnostic, errors first in source order.
        diagnostics: Vec<rpl_compiler::Diagnostic>,
    },
    /// A bytecode file that does not decode.
    Decode(rpl_bytecode::DecodeError),
    /// A module the verifier refuses.
    Verify(rpl_vm::VerifyError),
    /// Externs that do not link.
    Link(rpl_vm::LinkError),
    /// A misuse of the host API (a wrong name, type, index or ticket).
    Host(rpl_vm::HostError),
    /// A direct call that faulted or could not run.
    Call(rpl_vm::CallError),
    /// The real-time runtime could not start or answer.
    Runtime(crate::runtime::RuntimeError),
    /// The runtime refused an input.
    Send(crate::runtime::SendError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            #[cfg(feature = "compiler")]
            Error::Compile {
                source_name,
                diagnostics,
            } => {
                let errors: Vec<_> = diagnostics.iter().filter(|d| d.is_error()).collect();
                write!(f, "`{source_name}` has {} error", errors.len())?;
                if errors.len() != 1 {
                    f.write_str("s")?;
                }
                if let Some(d) = errors.first() {
                    write!(f, "; the first: [{}] {}", d.code, d.message)?;
                }
                Ok(())
            }
            Error::Decode(e) => write!(f, "bytecode: {e}"),
            Error::Verify(e) => write!(f, "verifier: {e}"),
            Error::Link(e) => write!(f, "link: {e}"),
            Error::Host(e) => write!(f, "host: {e}"),
            Error::Call(e) => write!(f, "call: {e}"),
            Error::Runtime(e) => write!(f, "runtime: {e}"),
            Error::Send(e) => write!(f, "runtime: {e}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            #[cfg(feature = "compiler")]
            Error::Compile { .. } => None,
            Error::Decode(e) => Some(e),
            Error::Verify(e) => Some(e),
            Error::Link(e) => Some(e),
            Error::Host(e) => Some(e),
            Error::Call(e) => Some(e),
            Error::Runtime(e) => Some(e),
            Error::Send(e) => Some(e),
        }
    }
}

macro_rules! from {
    ($($t:ty => $v:ident),* $(,)?) => {
        $(impl From<$t> for Error {
            fn from(e: $t) -> Error {
                Error::$v(e)
            }
        })*
    };
}

from! {
    rpl_bytecode::DecodeError => Decode,
    rpl_vm::VerifyError => Verify,
    rpl_vm::LinkError => Link,
    rpl_vm::HostError => Host,
    rpl_vm::CallError => Call,
    crate::runtime::RuntimeError => Runtime,
    crate::runtime::SendError => Send,
}

/// Compiles and verifies `source`: the program to build a [`crate::Vm`]
/// from.
///
/// # Errors
/// The source's diagnostics, or (never for the compiler's own output) the
/// verifier's refusal.
#[cfg(feature = "compiler")]
pub fn from_source(source: &str, source_name: &str) -> Result<rpl_vm::Verified, Error> {
    let compiled =
        rpl_compiler::compile(source, source_name).map_err(|diagnostics| Error::Compile {
            source_name: source_name.to_owned(),
            diagnostics,
        })?;
    Ok(rpl_vm::verify(compiled.module)?)
}

/// Decodes and verifies a `.rplc` file's bytes.
///
/// # Errors
/// The decoder's or the verifier's refusal.
pub fn from_bytecode(bytes: &[u8]) -> Result<rpl_vm::Verified, Error> {
    Ok(rpl_vm::verify(rpl_bytecode::decode(bytes)?)?)
}
