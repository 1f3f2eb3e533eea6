//! Linking: the host provides the module's externs by name, as wasm
//! imports. A missing extern, or one with another signature, is an error at
//! link time, before anything runs.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::interp::Host;
use crate::shape::Shape;
use crate::typed::{ExternFn, HostResult, IntoHostFn};
use crate::verify::Verified;
use alloc::collections::BTreeMap;
use core::any::{Any, TypeId};
use core::fmt;
use rpl_bytecode::{type_name, Type, Value};

struct HostDef {
    params: Vec<Shape>,
    ret: Shape,
    is_async: bool,
    func: Option<ExternFn>,
    /// The context type the function needs, if any.
    context: Option<(TypeId, &'static str)>,
    /// The typed handle to tell its extern index when linked
    /// ([`Linker::async_wrap`]).
    handle: Option<crate::typed::Slot>,
}

/// Why linking failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkError {
    /// The module imports an extern the host does not provide.
    Missing {
        /// The extern.
        name: String,
        /// Its signature in the program.
        signature: String,
    },
    /// The host provides it with another signature.
    Signature {
        /// The extern.
        name: String,
        /// Its signature in the program.
        module: String,
        /// The signature the host gave.
        host: String,
    },
    /// A host function needs a context of another type than the linker's.
    Context {
        /// The host function.
        name: String,
        /// The context type it takes.
        needs: &'static str,
        /// The linker's context type.
        has: &'static str,
    },
    /// A field of the VM's configuration is out of range
    /// (`Config::check`).
    Config {
        /// Which, and why.
        why: String,
    },
    /// The program needs more of something than the VM's limits allow.
    Limit {
        /// What there is too much of.
        what: &'static str,
        /// How many the program has.
        count: usize,
        /// How many the VM allows.
        limit: usize,
    },
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::Missing { name, signature } => {
                write!(f, "the program needs extern `{name}` ({signature}), which the host does not provide")
            }
            LinkError::Context { name, needs, has } => write!(
                f,
                "host function `{name}` takes a `{needs}` context, but the linker's context is `{has}`"
            ),
            LinkError::Config { why } => write!(f, "the VM's configuration is out of range: {why}"),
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

impl core::error::Error for LinkError {}

/// A signature as RPL writes it: `async fn(float, Pose) -> bool`.
fn signature(params: &[String], ret: &str, is_async: bool) -> String {
    format!(
        "{}fn({}) -> {ret}",
        if is_async { "async " } else { "" },
        params.join(", ")
    )
}

/// The program's signature of extern `x`, in its type names.
fn declared(x: &rpl_bytecode::module::ExternDef, types: &[rpl_bytecode::TypeDef]) -> String {
    let ps: Vec<String> = x.params.iter().map(|t| type_name(types, *t)).collect();
    signature(&ps, &type_name(types, x.ret), x.is_async)
}

/// The host's signature of `d`.
fn provided(d: &HostDef) -> String {
    let ps: Vec<String> = d.params.iter().map(|s| s.to_string()).collect();
    signature(&ps, &d.ret.to_string(), d.is_async)
}

/// Why `d` does not implement `x`, if it does not.
fn mismatch(
    d: &HostDef,
    x: &rpl_bytecode::module::ExternDef,
    types: &[rpl_bytecode::TypeDef],
) -> Option<String> {
    if d.is_async != x.is_async || d.params.len() != x.params.len() {
        return Some(String::new());
    }
    for (k, (s, t)) in d.params.iter().zip(&x.params).enumerate() {
        if let Err(e) = s.matches(*t, types) {
            return Some(format!(" (argument {}: {e})", k + 1));
        }
    }
    d.ret
        .matches(x.ret, types)
        .err()
        .map(|e| format!(" (the result: {e})"))
}

/// Collects the host's externs and its context, then links them to a
/// module.
#[derive(Default)]
pub struct Linker {
    defs: BTreeMap<String, HostDef>,
    context: Option<(Box<dyn Any + Send>, &'static str)>,
    /// Externs the host lacks return their type's zero value (the CLI's
    /// behaviour) instead of failing the link.
    pub allow_missing: bool,
    /// Set by [`Linker::uncaught_panics`].
    uncaught: bool,
}

impl Linker {
    /// Lets a host function's panic unwind instead of catching it as a
    /// fault of the caller: about 2.5 ns less per host call (BENCHMARKS.md),
    /// for hosts whose functions cannot panic or that build with
    /// `panic = "abort"`. A panic then unwinds through the VM, which must
    /// not be used again.
    pub fn uncaught_panics(&mut self) -> &mut Linker {
        self.uncaught = true;
        self
    }

    /// A linker with no externs and no context.
    pub fn new() -> Linker {
        Linker::default()
    }

    /// Gives the VM a host context: every host function made with
    /// [`Linker::func_wrap`] that takes `&mut C` first gets it, and the
    /// host reads it between ticks with `Vm::context`. No `Arc<Mutex>`.
    pub fn context<C: Any + Send>(&mut self, ctx: C) -> &mut Linker {
        self.context = Some((Box::new(ctx), core::any::type_name::<C>()));
        self
    }

    /// Provides sync extern `name` as a typed closure, whose RPL signature
    /// comes from its own types: `|v: f64| -> bool`, or with the context
    /// first, `|cart: &mut Cart, v: f64| -> bool`. Arguments are `i64`,
    /// `f64`, `bool`, `String` or `Duration`; the result one of those,
    /// `()`, or a `Result` whose error faults the caller.
    pub fn func_wrap<M>(&mut self, name: &str, f: impl IntoHostFn<M>) -> &mut Linker {
        fn params_of<M, F: IntoHostFn<M>>(_: &F) -> (Vec<Shape>, Shape) {
            (F::params(), F::ret())
        }
        fn context_of<M, F: IntoHostFn<M>>(_: &F) -> Option<(TypeId, &'static str)> {
            F::context()
        }
        let (params, ret) = params_of(&f);
        let context = context_of(&f);
        self.defs.insert(
            name.to_owned(),
            HostDef {
                params,
                ret,
                is_async: false,
                func: Some(f.into_extern()),
                context,
                handle: None,
            },
        );
        self
    }

    /// Provides a sync extern with its signature written out and its
    /// arguments as values.
    pub fn func(
        &mut self,
        name: &str,
        params: &[Type],
        ret: Type,
        mut f: impl FnMut(&[Value]) -> Result<Value, String> + Send + 'static,
    ) -> &mut Linker {
        self.defs.insert(
            name.to_owned(),
            HostDef {
                params: params.iter().map(|t| Shape::Is(*t)).collect(),
                ret: Shape::Is(ret),
                is_async: false,
                func: Some(Box::new(move |_: &mut dyn Any, args: &[Value]| f(args))),
                context: None,
                handle: None,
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
                params: params.iter().map(|t| Shape::Is(*t)).collect(),
                ret: Shape::Is(ret),
                is_async: true,
                func: None,
                context: None,
                handle: None,
            },
        );
        self
    }

    /// Declares async extern `name` with the RPL signature of its Rust
    /// types, `A` a tuple of arguments and `R` the result (as
    /// [`Linker::func_wrap`]'s), and gives the handle that tells its calls
    /// apart and reads their arguments as `A`
    /// ([`crate::typed::AsyncExtern::args`]): no lookup by name or position.
    /// The signature is checked when the VM links, as a sync one's is.
    pub fn async_wrap<A: crate::typed::HostArgs, R: HostResult>(
        &mut self,
        name: &str,
    ) -> crate::typed::AsyncExtern<A, R> {
        let h = crate::typed::AsyncExtern::new(name);
        self.defs.insert(
            name.to_owned(),
            HostDef {
                params: A::shapes(),
                ret: R::shape(),
                is_async: true,
                func: None,
                context: None,
                handle: Some(h.slot()),
            },
        );
        h
    }

    /// Resolves every import of `program`.
    ///
    /// # Errors
    /// The first extern that is missing or has another signature.
    pub fn link(mut self, program: &Verified) -> Result<Linked, LinkError> {
        let m = program.module();
        let (ctx, has): (Box<dyn Any + Send>, &'static str) =
            self.context.take().unwrap_or((Box::new(()), "()"));
        for (name, d) in &self.defs {
            if let Some((id, needs)) = d.context {
                if (*ctx).type_id() != id {
                    return Err(LinkError::Context {
                        name: name.clone(),
                        needs,
                        has,
                    });
                }
            }
        }
        let mut externs = Vec::with_capacity(m.externs.len());
        let mut host_async = Vec::with_capacity(m.externs.len());
        for (i, x) in m.externs.iter().enumerate() {
            match self.defs.remove(&x.name) {
                Some(d) => {
                    if let Some(why) = mismatch(&d, x, &m.types) {
                        let (module, mut host) = (declared(x, &m.types), provided(&d));
                        // Same names, other fields: say which.
                        if module == host {
                            host += &why;
                        }
                        return Err(LinkError::Signature {
                            name: x.name.clone(),
                            module,
                            host,
                        });
                    }
                    if let Some(h) = &d.handle {
                        h.set(i as u32);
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
                        signature: declared(x, &m.types),
                    })
                }
            }
        }
        let rets = m
            .externs
            .iter()
            .map(|x| Value::zero_in(x.ret, &m.types))
            .collect();
        Ok(Linked {
            ctx,
            externs,
            rets,
            host_async,
            logs: Vec::new(),
            journal: Vec::new(),
            record_calls: false,
            record_logs: false,
            catch: !self.uncaught,
        })
    }
}

/// A sync extern call or a log line, as the program made it.
#[derive(Clone, Debug, PartialEq)]
pub enum Journal {
    /// `(extern, arguments)`.
    Call(u32, Vec<Value>),
    /// A `log(...)` line.
    Log(String),
}

/// The host side of a linked module: extern implementations by index and
/// the log lines the program wrote.
pub struct Linked {
    /// The host context (`()` when the host gave none).
    pub(crate) ctx: Box<dyn Any + Send>,
    externs: Vec<Option<ExternFn>>,
    /// What an extern the host lacks returns: its type's zero value.
    rets: Vec<Value>,
    host_async: Vec<bool>,
    /// `log(...)` lines, oldest first, until the host takes them.
    pub logs: Vec<String>,
    /// With `record_calls` and `record_logs`: the sync extern calls made
    /// and the lines logged, in the order the program made them, until
    /// the scheduler traces them (then log lines go here, not to `logs`).
    pub journal: Vec<Journal>,
    /// Whether the `journal` keeps the calls (the scheduler's does when
    /// its trace is [`crate::Trace::Full`]).
    pub record_calls: bool,
    /// Whether the `journal` keeps the log lines (the scheduler's does).
    pub record_logs: bool,
    /// Whether a host function's panic is caught as a fault (without
    /// `std` there is no unwinding to catch).
    #[cfg_attr(not(feature = "std"), allow(dead_code))]
    catch: bool,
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
            self.journal.push(Journal::Call(ext, args.to_vec()));
        }
        match self.externs.get_mut(ext as usize) {
            // A host function that panics faults its caller like one that
            // returns an error; the VM has not unwound, so it stays whole.
            #[cfg(feature = "std")]
            Some(Some(f)) if !self.catch => f(&mut *self.ctx, args),
            #[cfg(feature = "std")]
            Some(Some(f)) => {
                let ctx = &mut *self.ctx;
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(ctx, args)))
                    .unwrap_or_else(|p| Err(format!("panicked: {}", panic_text(p.as_ref()))))
            }
            // Without `std` there is no unwinding to catch (`panic = "abort"`).
            #[cfg(not(feature = "std"))]
            Some(Some(f)) => f(&mut *self.ctx, args),
            _ => Ok(self.rets.get(ext as usize).cloned().unwrap_or_default()),
        }
    }

    fn log(&mut self, text: String) {
        if self.record_logs {
            self.journal.push(Journal::Log(text));
        } else {
            self.logs.push(text);
        }
    }
}

#[cfg(feature = "std")]
/// The message of a panic payload (`panic!("…")` gives a `&str` or a
/// `String`).
fn panic_text(p: &(dyn core::any::Any + Send)) -> &str {
    p.downcast_ref::<&str>()
        .copied()
        .or_else(|| p.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("a panic without a message")
}
