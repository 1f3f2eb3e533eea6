//! The typed side of the embedding API: Rust types that stand for RPL
//! types, host functions whose RPL signature comes from the closure's own
//! types, and handles that resolve a name once.
//!
//! ```
//! use rpl_vm::{Config, Linker, TickInputs, Vm};
//!
//! #[derive(Default)]
//! struct Cart { speed: f64 }
//!
//! let src = "sensor battery: float; extern fn drive(v: float) -> bool;
//!     @Low [battery] { when battery < 0.2 { fire(); } } $Stop { let ok = drive(0.0); }
//!     #@Low { join $Stop; }";
//! let module = rpl_compiler::compile(src, "cart.rpl").unwrap().module;
//! let mut linker = Linker::new();
//! linker.context(Cart { speed: 1.0 });
//! linker.func_wrap("drive", |cart: &mut Cart, v: f64| { cart.speed = v; true });
//! let mut vm = Vm::new(rpl_vm::verify(module).unwrap(), linker, Config::default()).unwrap();
//! let battery = vm.sensor::<f64>("battery").unwrap();
//! vm.tick(TickInputs::default().set(battery, 0.9)).unwrap();
//! vm.tick(TickInputs::default().set(battery, 0.1)).unwrap();
//! assert_eq!(vm.context::<Cart>().unwrap().speed, 0.0);
//! ```

#[allow(unused_imports)]
use crate::prelude::*;
use crate::shape::Shape;
use core::any::Any;
use core::fmt::Display;
use core::marker::PhantomData;
use rpl_bytecode::ids::{BehId, EventId, SensorId};
use rpl_bytecode::{Str, Type, Value};

/// A host function as the linker stores it: gets the host context and the
/// arguments, returns the result or a message that faults the calling
/// behaviour. [`crate::Linker::func_wrap`] builds one from a typed closure
/// ([`IntoHostFn::into_extern`]).
pub type ExternFn = Box<dyn FnMut(&mut dyn Any, &[Value]) -> Result<Value, String> + Send>;

/// A Rust type that stands for an RPL type in host functions and handles:
/// the scalars (`i64`, `f64`, `bool`, `String`, [`Str`], `Duration`) and
/// records ([`crate::record!`]).
pub trait HostType: Sized + 'static {
    /// The RPL type it stands for, matched against the module's when the
    /// VM links or a handle resolves.
    fn shape() -> Shape;
    /// The Rust value of an RPL value of its type; `None` for a value of
    /// another kind or out of the Rust type's range.
    fn from_value(v: &Value) -> Option<Self>;
    /// The RPL value.
    fn into_value(self) -> Value;
    /// Whether `held` is this value already, so that writing it changes
    /// nothing ([`crate::Vm::write`]); `false` when it cannot tell at
    /// once (a record), and the write goes the long way.
    fn is_held(&self, held: &Value) -> bool {
        let _ = held;
        false
    }
}

/// The Rust types that are one RPL value kind as they are.
macro_rules! host_type_as_is {
    ($($rust:ty => $kind:ident),*) => {$(
        impl HostType for $rust {
            fn shape() -> Shape {
                Shape::Is(Type::$kind)
            }
            fn from_value(v: &Value) -> Option<$rust> {
                match v {
                    Value::$kind(x) => Some(*x),
                    _ => None,
                }
            }
            fn into_value(self) -> Value {
                Value::$kind(self)
            }
            #[inline]
            fn is_held(&self, held: &Value) -> bool {
                // Floats by their bits, as a tick's check compares them.
                matches!(held, Value::$kind(x) if Bits::bits(x) == Bits::bits(self))
            }
        }
    )*};
}
host_type_as_is!(i64 => Int, f64 => Float);

/// A number's bits, for a compare that tells `-0.0` from `0.0` and a NaN
/// from itself the same way every time.
trait Bits {
    fn bits(&self) -> u64;
}
impl Bits for i64 {
    fn bits(&self) -> u64 {
        *self as u64
    }
}
impl Bits for f64 {
    fn bits(&self) -> u64 {
        self.to_bits()
    }
}

impl HostType for bool {
    fn shape() -> Shape {
        Shape::Is(Type::Bool)
    }
    fn from_value(v: &Value) -> Option<bool> {
        match v {
            Value::Int(0) => Some(false),
            Value::Int(1) => Some(true),
            _ => None,
        }
    }
    fn into_value(self) -> Value {
        Value::Int(i64::from(self))
    }
    #[inline]
    fn is_held(&self, held: &Value) -> bool {
        matches!(held, Value::Int(x) if *x == i64::from(*self))
    }
}

impl HostType for String {
    fn shape() -> Shape {
        Shape::Is(Type::String)
    }
    fn from_value(v: &Value) -> Option<String> {
        Str::from_value(v).map(|s| s.as_str().to_owned())
    }
    fn into_value(self) -> Value {
        Str::unmetered(self).into_value()
    }
    #[inline]
    fn is_held(&self, held: &Value) -> bool {
        matches!(held, Value::Str(x) if x.as_str() == self.as_str())
    }
}

/// The VM's own string: a host that keeps one and writes clones of it
/// copies no text and allocates nothing (a `String` becomes a new
/// `Str` on every write).
impl HostType for Str {
    fn shape() -> Shape {
        Shape::Is(Type::String)
    }
    fn from_value(v: &Value) -> Option<Str> {
        match v {
            Value::Str(s) => Some(s.clone()),
            _ => None,
        }
    }
    fn into_value(self) -> Value {
        Value::Str(self)
    }
    #[inline]
    fn is_held(&self, held: &Value) -> bool {
        matches!(held, Value::Str(x) if x == self)
    }
}

/// A duration: RPL's are signed microseconds, so a negative one does not
/// convert.
impl HostType for core::time::Duration {
    fn shape() -> Shape {
        Shape::Is(Type::Duration)
    }
    fn from_value(v: &Value) -> Option<core::time::Duration> {
        match v {
            Value::Int(us) => u64::try_from(*us)
                .ok()
                .map(core::time::Duration::from_micros),
            _ => None,
        }
    }
    fn into_value(self) -> Value {
        Value::Int(i64::try_from(self.as_micros()).unwrap_or(i64::MAX))
    }
}

/// What a host function may return: `()`, a [`HostType`], or a `Result`
/// of either whose error is shown in the fault of the calling behaviour.
pub trait HostResult {
    /// The RPL return type.
    fn shape() -> Shape;
    /// The RPL value, or the message to fault with.
    fn into_result(self) -> Result<Value, String>;
}

impl HostResult for () {
    fn shape() -> Shape {
        Shape::Is(Type::Unit)
    }
    fn into_result(self) -> Result<Value, String> {
        Ok(Value::Int(0))
    }
}

impl<T: HostType> HostResult for T {
    fn shape() -> Shape {
        T::shape()
    }
    fn into_result(self) -> Result<Value, String> {
        Ok(self.into_value())
    }
}

impl<T: HostResult, E: Display> HostResult for Result<T, E> {
    fn shape() -> Shape {
        T::shape()
    }
    fn into_result(self) -> Result<Value, String> {
        self.map_err(|e| e.to_string())?.into_result()
    }
}

/// Marks a host function that takes the host context first.
pub struct WithContext<C>(PhantomData<fn(C)>);

/// A Rust closure that can be an RPL host function: `FnMut(A, B, …) -> R`
/// or `FnMut(&mut C, A, B, …) -> R` where `C` is the [`Linker`]'s context,
/// the arguments are [`HostType`]s and `R` a [`HostResult`]. `M` is a
/// marker that tells the two kinds apart; it is always inferred.
///
/// [`Linker`]: crate::Linker
pub trait IntoHostFn<M>: Send + 'static {
    /// The RPL parameter types.
    fn params() -> Vec<Shape>;
    /// The RPL return type.
    fn ret() -> Shape;
    /// The context type it needs, if any.
    fn context() -> Option<(core::any::TypeId, &'static str)>;
    /// The function the linker stores.
    fn into_extern(self) -> ExternFn;
}

/// The message for an argument the VM's checks should have made right.
fn bad_arg(i: usize) -> String {
    format!("argument {} has the wrong type", i + 1)
}

macro_rules! impl_into_host_fn {
    ($($a:ident),*) => {
        impl<F, R, $($a,)*> IntoHostFn<(R, $($a,)*)> for F
        where
            F: FnMut($($a),*) -> R + Send + 'static,
            R: HostResult,
            $($a: HostType,)*
        {
            fn params() -> Vec<Shape> {
                vec![$($a::shape()),*]
            }
            fn ret() -> Shape {
                R::shape()
            }
            fn context() -> Option<(core::any::TypeId, &'static str)> {
                None
            }
            #[allow(non_snake_case, unused_mut, unused_variables, unused_assignments)]
            fn into_extern(mut self) -> ExternFn {
                Box::new(move |_ctx: &mut dyn Any, args: &[Value]| {
                    let mut i = 0;
                    $(
                        let $a = args.get(i).and_then($a::from_value).ok_or_else(|| bad_arg(i))?;
                        i += 1;
                    )*
                    (self)($($a),*).into_result()
                })
            }
        }

        impl<C, F, R, $($a,)*> IntoHostFn<(WithContext<C>, R, $($a,)*)> for F
        where
            C: Any + Send,
            F: FnMut(&mut C, $($a),*) -> R + Send + 'static,
            R: HostResult,
            $($a: HostType,)*
        {
            fn params() -> Vec<Shape> {
                vec![$($a::shape()),*]
            }
            fn ret() -> Shape {
                R::shape()
            }
            fn context() -> Option<(core::any::TypeId, &'static str)> {
                Some((core::any::TypeId::of::<C>(), core::any::type_name::<C>()))
            }
            #[allow(non_snake_case, unused_mut, unused_variables, unused_assignments)]
            fn into_extern(mut self) -> ExternFn {
                Box::new(move |ctx: &mut dyn Any, args: &[Value]| {
                    let ctx = ctx.downcast_mut::<C>().ok_or_else(|| {
                        format!("the host context is not a `{}`", core::any::type_name::<C>())
                    })?;
                    let mut i = 0;
                    $(
                        let $a = args.get(i).and_then($a::from_value).ok_or_else(|| bad_arg(i))?;
                        i += 1;
                    )*
                    (self)(ctx, $($a),*).into_result()
                })
            }
        }
    };
}

impl_into_host_fn!();
impl_into_host_fn!(A1);
impl_into_host_fn!(A1, A2);
impl_into_host_fn!(A1, A2, A3);
impl_into_host_fn!(A1, A2, A3, A4);
impl_into_host_fn!(A1, A2, A3, A4, A5);
impl_into_host_fn!(A1, A2, A3, A4, A5, A6);

/// A sensor resolved by name, with the Rust type of its values
/// ([`crate::Vm::sensor`]).
pub struct Sensor<T> {
    pub(crate) id: SensorId,
    _t: PhantomData<fn() -> T>,
}

impl<T> Sensor<T> {
    pub(crate) fn new(id: SensorId) -> Sensor<T> {
        Sensor {
            id,
            _t: PhantomData,
        }
    }

    /// Its row in the module's sensor table.
    pub fn id(&self) -> SensorId {
        self.id
    }
}

impl<T> Clone for Sensor<T> {
    fn clone(&self) -> Sensor<T> {
        *self
    }
}
impl<T> Copy for Sensor<T> {}

impl<T> core::fmt::Debug for Sensor<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Sensor({})", self.id.0)
    }
}

/// An event resolved by name ([`crate::Vm::event`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event {
    pub(crate) id: EventId,
}

impl Event {
    /// Its row in the module's event table.
    pub fn id(&self) -> EventId {
        self.id
    }
}

/// A behaviour resolved by name ([`crate::Vm::behaviour`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Behaviour {
    pub(crate) id: BehId,
}

impl Behaviour {
    /// Its row in the module's behaviour table.
    pub fn id(&self) -> BehId {
        self.id
    }
}

/// The arguments of an extern as a tuple of [`HostType`]s: `()`, `(f64,)`,
/// `(f64, f64)`, … up to five.
pub trait HostArgs: Sized + 'static {
    /// The RPL parameter types.
    fn shapes() -> Vec<Shape>;
    /// The tuple of `values`; `None` if their number or a kind differs.
    fn from_values(values: &[Value]) -> Option<Self>;
}

macro_rules! impl_host_args {
    ($($a:ident),*) => {
        impl<$($a: HostType,)*> HostArgs for ($($a,)*) {
            fn shapes() -> Vec<Shape> {
                vec![$($a::shape()),*]
            }
            #[allow(non_snake_case, unused_variables)]
            fn from_values(values: &[Value]) -> Option<Self> {
                match values {
                    [$($a),*] => Some(($($a::from_value($a)?,)*)),
                    _ => None,
                }
            }
        }
    };
}

impl_host_args!();
impl_host_args!(A1);
impl_host_args!(A1, A2);
impl_host_args!(A1, A2, A3);
impl_host_args!(A1, A2, A3, A4);
impl_host_args!(A1, A2, A3, A4, A5);

/// Where a typed handle learns its extern's index, when the VM links.
#[derive(Clone, Debug)]
pub(crate) struct Slot(alloc::sync::Arc<core::sync::atomic::AtomicU32>);

impl Slot {
    /// Nothing linked yet.
    const UNSET: u32 = u32::MAX;

    pub(crate) fn set(&self, i: u32) {
        self.0.store(i, core::sync::atomic::Ordering::Relaxed);
    }

    fn get(&self) -> Option<u32> {
        let i = self.0.load(core::sync::atomic::Ordering::Relaxed);
        (i != Slot::UNSET).then_some(i)
    }
}

/// An async extern declared with [`crate::Linker::async_wrap`]: its calls
/// are told apart by the handle, not by a name or a position, and read
/// with their Rust types.
///
/// ```
/// use rpl_vm::{Config, Linker, TickInputs, Vm};
///
/// let src = "extern async fn walk_to(x: float, y: float) -> bool; @Go;
///     $Walk { let ok = walk_to(2.0, 3.5); } #@Go { join $Walk; }";
/// let program = rpl_vm::verify(rpl_compiler::compile(src, "w.rpl").unwrap().module).unwrap();
/// let mut linker = Linker::new();
/// let walk_to = linker.async_wrap::<(f64, f64), bool>("walk_to");
/// let mut vm = Vm::new(program, linker, Config::default()).unwrap();
/// let go = vm.event("Go").unwrap();
/// let report = vm.tick(TickInputs::default().emit(go, vec![])).unwrap();
/// let call = &report.async_calls[0];
/// assert_eq!(walk_to.args(call), Some((2.0, 3.5)));
/// let ticket = call.ticket;
/// let mut done = TickInputs::default();
/// walk_to.complete(&mut done, ticket, true);
/// vm.tick(&done).unwrap();
/// ```
pub struct AsyncExtern<A, R> {
    slot: Slot,
    name: String,
    _t: PhantomData<fn(A) -> R>,
}

impl<A: HostArgs, R: HostResult> AsyncExtern<A, R> {
    pub(crate) fn new(name: &str) -> AsyncExtern<A, R> {
        AsyncExtern {
            slot: Slot(alloc::sync::Arc::new(core::sync::atomic::AtomicU32::new(
                Slot::UNSET,
            ))),
            name: name.to_owned(),
            _t: PhantomData,
        }
    }

    pub(crate) fn slot(&self) -> Slot {
        self.slot.clone()
    }

    /// The extern's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its row in the module's extern table, once a VM has linked it.
    pub fn id(&self) -> Option<rpl_bytecode::ids::ExternId> {
        self.slot.get().map(rpl_bytecode::ids::ExternId)
    }

    /// The arguments of `call` if it is a call of this extern.
    pub fn args(&self, call: &crate::AsyncCall) -> Option<A> {
        if self.slot.get() != Some(call.ext.0) {
            return None;
        }
        A::from_values(&call.args)
    }

    /// Completes call `ticket` with `result` in `inputs` (an `Err` fails
    /// it: the waiting behaviour faults with the message).
    pub fn complete<'i>(
        &self,
        inputs: &'i mut crate::TickInputs,
        ticket: crate::Ticket,
        result: R,
    ) -> &'i mut crate::TickInputs {
        inputs.complete(ticket, result.into_result())
    }
}

impl<A, R> core::fmt::Debug for AsyncExtern<A, R> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "AsyncExtern({:?})", self.name)
    }
}

/// A global resolved by name ([`crate::Vm::global_handle`]), of a checked
/// Rust type: `vm.get(global)` reads it.
pub struct Global<T> {
    pub(crate) id: rpl_bytecode::ids::GlobalId,
    _t: PhantomData<fn() -> T>,
}

impl<T> Global<T> {
    pub(crate) fn new(id: rpl_bytecode::ids::GlobalId) -> Global<T> {
        Global {
            id,
            _t: PhantomData,
        }
    }

    /// Its row in the module's global table.
    pub fn id(&self) -> rpl_bytecode::ids::GlobalId {
        self.id
    }
}

impl<T> Clone for Global<T> {
    fn clone(&self) -> Global<T> {
        *self
    }
}
impl<T> Copy for Global<T> {}

impl<T> core::fmt::Debug for Global<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Global({})", self.id.0)
    }
}
