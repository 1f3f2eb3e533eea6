//! Linking: the host provides the module's externs by name, as wasm
//! imports. A missing extern, or one with another signature, is an error at
//! link time, before anything runs.

use crate::interp::Host;
use crate::verify::Verified;
use rpl_bytecode::{Type, Value};
use std::collections::BTreeMap;
use std::fmt;

/// A host function: gets the arguments, returns the result or a message
/// that faults the calling behaviour.
pub type ExternFn = Box<dyn FnMut(&[Value]) -> Result<Value, String> + Send>;

struct HostDef {
    params: Vec<Type>,
    ret: Type,
    is_async: bool,
    func: Option<ExternFn>,
}

/// Why linking failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkError {
    /// The module imports an extern the host does not provide.
    Missing { name: String, signature: String },
    /// The host provides it with another signature.
    Signature {
        name: String,
        module: String,
        host: String,
    },
    /// The program needs more of something than the VM's limits allow.
    Limit {
        what: &'static str,
        count: usize,
        limit: usize,
    },
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::Missing { name, signature } => {
                write!(f, "the program needs extern `{name}` ({signature}), which the host does not provide")
            }
            LinkError::Limit { what, count, limit } => {
                write!(
                    f,
                    "the program has {count} {what}, over this VM's limit of {limit}"
                )
            }
            LinkError::Signature { name, module, host } => {
                write!(
                    f,
                    "extern `{name}`: the program declares {module} but the host provides {host}"
                )
            }
        }
    }
}

impl std::error::Error for LinkError {}

fn signature(params: &[Type], ret: Type, is_async: bool) -> String {
    let ps: Vec<&str> = params.iter().map(|t| t.name()).collect();
    format!(
        "{}fn({}) -> {ret}",
        if is_async { "async " } else { "" },
        ps.join(", ")
    )
}

/// Collects the host's externs, then links them to a module.
#[derive(Default)]
pub struct Linker {
    defs: BTreeMap<String, HostDef>,
    /// Externs the host lacks return their type's zero value (the CLI's
    /// behaviour) instead of failing the link.
    pub allow_missing: bool,
}

impl Linker {
    pub fn new() -> Linker {
        Linker::default()
    }

    /// Provides a sync extern.
    pub fn func(
        &mut self,
        name: &str,
        params: &[Type],
        ret: Type,
        f: impl FnMut(&[Value]) -> Result<Value, String> + Send + 'static,
    ) -> &mut Linker {
        self.defs.insert(
            name.to_owned(),
            HostDef {
                params: params.to_vec(),
                ret,
                is_async: false,
                func: Some(Box::new(f)),
            },
        );
        self
    }

    /// Declares an async extern; its calls reach the host as tickets that
    /// the host completes later.
    pub fn async_func(&mut self, name: &str, params: &[Type], ret: Type) -> &mut Linker {
        self.defs.insert(
            name.to_owned(),
            HostDef {
                params: params.to_vec(),
                ret,
                is_async: true,
                func: None,
            },
        );
        self
    }

    /// Resolves every import of `program`.
    ///
    /// # Errors
    /// The first extern that is missing or has another signature.
    pub fn link(mut self, program: &Verified) -> Result<Linked, LinkError> {
        let m = program.module();
        let mut externs = Vec::with_capacity(m.externs.len());
        let mut host_async = Vec::with_capacity(m.externs.len());
        for x in &m.externs {
            let want = signature(&x.params, x.ret, x.is_async);
            match self.defs.remove(&x.name) {
                Some(d) => {
                    let have = signature(&d.params, d.ret, d.is_async);
                    if have != want {
                        return Err(LinkError::Signature {
                            name: x.name.clone(),
                            module: want,
                            host: have,
                        });
                    }
                    externs.push(d.func);
                    host_async.push(d.is_async);
                }
                None if self.allow_missing => {
                    externs.push(None);
                    host_async.push(false);
                }
                None => {
                    return Err(LinkError::Missing {
                        name: x.name.clone(),
                        signature: want,
                    })
                }
            }
        }
        let rets = m.externs.iter().map(|x| x.ret).collect();
        Ok(Linked {
            externs,
            rets,
            host_async,
            logs: Vec::new(),
            calls: Vec::new(),
            record_calls: false,
        })
    }
}

/// The host side of a linked module: extern implementations by index and
/// the log lines the program wrote.
pub struct Linked {
    externs: Vec<Option<ExternFn>>,
    rets: Vec<Type>,
    host_async: Vec<bool>,
    /// `log(...)` lines, oldest first, until the host takes them.
    pub logs: Vec<String>,
    /// Sync extern calls made, `(extern, arguments)`, oldest first, until
    /// the scheduler traces them.
    pub calls: Vec<(u32, Vec<Value>)>,
    /// Whether to record `calls` (the scheduler does, to trace them).
    pub record_calls: bool,
}

impl Linked {
    /// Whether the host provides extern `ext` (otherwise it returns its
    /// type's zero value).
    pub fn provides(&self, ext: u32) -> bool {
        self.externs.get(ext as usize).is_some_and(Option::is_some)
    }

    /// Whether the host completes async extern `ext` itself; if not, the
    /// VM completes it in the next tick with its type's zero value.
    pub fn provides_async(&self, ext: u32) -> bool {
        self.host_async.get(ext as usize).copied().unwrap_or(false)
    }
}

impl Host for Linked {
    fn call_extern(&mut self, ext: u32, args: &[Value]) -> Result<Value, String> {
        if self.record_calls {
            self.calls.push((ext, args.to_vec()));
        }
        match self.externs.get_mut(ext as usize) {
            // A host function that panics faults its caller like one that
            // returns an error; the VM has not unwound, so it stays whole.
            Some(Some(f)) => std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(args)))
                .unwrap_or_else(|p| Err(format!("panicked: {}", panic_text(p.as_ref())))),
            _ => Ok(Value::zero(
                self.rets.get(ext as usize).copied().unwrap_or(Type::Unit),
            )),
        }
    }

    fn log(&mut self, text: String) {
        self.logs.push(text);
    }
}

/// The message of a panic payload (`panic!("…")` gives a `&str` or a
/// `String`).
fn panic_text(p: &(dyn std::any::Any + Send)) -> &str {
    p.downcast_ref::<&str>()
        .copied()
        .or_else(|| p.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("a panic without a message")
}
