//! The RPL type a Rust type stands for, as a shape matched against a
//! module's types when a VM links or a handle resolves: a scalar is its
//! [`Type`]; a record (a struct made with [`crate::record!`]) is its name
//! and its fields, matched by name and position, since a record's index
//! in the type table is the module's own.
#[allow(unused_imports)]
use crate::prelude::*;

use core::fmt;
use rpl_bytecode::{type_name, Type, TypeDef};

/// What RPL type a host type stands for.
#[derive(Clone, Copy)]
pub enum Shape {
    /// A scalar type, as it is.
    Is(Type),
    /// A record type, by name and fields.
    Record(&'static RecordShape),
}

/// A field of a [`RecordShape`]: its name, and the shape of its Rust type
/// (a function, so that a record's shape can name another record's).
pub type FieldShape = (&'static str, fn() -> Shape);

/// A Rust struct's record type: its name and its fields in order, each
/// with the shape of its Rust type.
pub struct RecordShape {
    /// The RPL record type's name.
    pub name: &'static str,
    /// The fields, in the order the RPL type declares them.
    pub fields: &'static [FieldShape],
}

impl Shape {
    /// Whether a value of the host type can stand for RPL type `t` of a
    /// module whose types are `types`: `Err` says where they differ, in
    /// RPL's names.
    ///
    /// # Errors
    /// The first difference: another type, another record name, a field
    /// missing, extra or out of place, or a field of another type.
    pub fn matches(self, t: Type, types: &[TypeDef]) -> Result<(), String> {
        match self {
            Shape::Is(x) if x == t => Ok(()),
            Shape::Record(r) => {
                let Some(TypeDef::Record { name, fields }) = types.get(record_index(t)?) else {
                    return Err(format!("{} is not a record", type_name(types, t)));
                };
                if name != r.name {
                    return Err(format!("the record is `{name}`, not `{}`", r.name));
                }
                for (k, (rpl, rust)) in fields.iter().zip(r.fields).enumerate() {
                    if rpl.0 != rust.0 {
                        return Err(format!(
                            "field {} of `{name}` is `{}` in RPL and `{}` in Rust (fields match by name, in order)",
                            k + 1,
                            rpl.0,
                            rust.0
                        ));
                    }
                    (rust.1)()
                        .matches(rpl.1, types)
                        .map_err(|e| format!("`{name}.{}`: {e}", rpl.0))?;
                }
                if fields.len() != r.fields.len() {
                    return Err(format!(
                        "`{name}` has {} fields in RPL and {} in Rust",
                        fields.len(),
                        r.fields.len()
                    ));
                }
                Ok(())
            }
            Shape::Is(x) => Err(format!("a {}, not a {x}", type_name(types, t))),
        }
    }

    /// The scalar type, if it is one.
    pub fn scalar(self) -> Option<Type> {
        match self {
            Shape::Is(t) => Some(t),
            Shape::Record(_) => None,
        }
    }
}

fn record_index(t: Type) -> Result<usize, String> {
    match t {
        Type::Record(i) => Ok(i as usize),
        other => Err(format!("a {other}, not a record")),
    }
}

/// As RPL writes the type: `float`, or the record's name.
impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Shape::Is(t) => write!(f, "{t}"),
            Shape::Record(r) => f.write_str(r.name),
        }
    }
}

impl fmt::Debug for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Shape({self})")
    }
}

/// Defines a Rust struct that stands for an RPL record type, matched by
/// its name and its fields' names in order when the VM links (or a handle
/// resolves): a sensor, an extern's argument or result, or an event's
/// value. The fields' types are [`crate::HostType`]s, records included.
///
/// ```
/// rpl_vm::record! {
///     #[derive(Debug, PartialEq)]
///     pub struct Pose { pub x: f64, pub y: f64, pub theta: f64 }
/// }
/// let src = "type Pose = { x: float, y: float, theta: float }; sensor odom: Pose;";
/// let module = rpl_compiler::compile(src, "p.rpl").unwrap().module;
/// let vm = rpl_vm::Vm::new(rpl_vm::verify(module).unwrap(), rpl_vm::Linker::new(),
///     rpl_vm::Config::default()).unwrap();
/// let odom = vm.sensor::<Pose>("odom").unwrap();
/// assert_eq!(vm.read(odom), Some(Pose { x: 0.0, y: 0.0, theta: 0.0 }));
/// ```
#[macro_export]
macro_rules! record {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $($(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty),* $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $($(#[$fmeta])* $fvis $field: $ty),*
        }

        impl $crate::HostType for $name {
            fn shape() -> $crate::Shape {
                static SHAPE: $crate::RecordShape = $crate::RecordShape {
                    name: stringify!($name),
                    fields: &[$((stringify!($field), <$ty as $crate::HostType>::shape)),*],
                };
                $crate::Shape::Record(&SHAPE)
            }

            #[allow(unused_variables, unused_mut, unused_assignments)]
            fn from_value(v: &$crate::__Value) -> Option<Self> {
                let items = v.items()?;
                let mut it = items.iter();
                let out = $name {
                    $($field: <$ty as $crate::HostType>::from_value(it.next()?)?),*
                };
                it.next().is_none().then_some(out)
            }

            fn into_value(self) -> $crate::__Value {
                $crate::__Value::record($crate::__vec![
                    $(<$ty as $crate::HostType>::into_value(self.$field)),*
                ])
            }
        }
    };
}
