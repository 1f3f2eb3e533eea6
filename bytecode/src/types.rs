//! Value types of RPL.
#[allow(unused_imports)]
use crate::prelude::*;

use core::fmt;

/// The static type of an RPL value.
///
/// `Unit` is the type of calls that return nothing; it has no literal and
/// cannot be stored in a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Type {
    /// No value: the result of a function without `-> T`.
    Unit,
    /// 64-bit signed integer. Overflow is a runtime fault.
    Int,
    /// IEEE-754 binary64.
    Float,
    /// `true` or `false`.
    Bool,
    /// Immutable UTF-8 text.
    String,
    /// A span of virtual time, counted in whole microseconds (i64).
    Duration,
    /// A record (`type Pose = { x: float, … }`), by index in the module's
    /// type table ([`TypeDef::Record`]).
    Record(u16),
    /// A bounded list (`[Pose; 16]`), by index in the type table
    /// ([`TypeDef::List`]).
    List(u16),
    /// An enum (`enum Mode { Idle, … }`), by index in the type table
    /// ([`TypeDef::Enum`]). At run time a variant is its index, an int.
    Enum(u16),
    /// A bounded map (`{string: int; 8}`), by index in the type table
    /// ([`TypeDef::Map`]).
    Map(u16),
}

/// A composite type: an entry of the module's type table. An entry refers
/// only to entries before it, so no type contains itself and every value
/// has a size known at compile time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TypeDef {
    /// Named fields, in declaration order; a value holds them by position.
    Record {
        /// The type's name.
        name: String,
        /// The fields and their types (at least one, at most 255).
        fields: Vec<(String, Type)>,
    },
    /// At most `cap` values of `elem`.
    List {
        /// The element type.
        elem: Type,
        /// The capacity, fixed at compile time (1..=65535).
        cap: u16,
    },
    /// Named variants, numbered from 0 in declaration order.
    Enum {
        /// The type's name.
        name: String,
        /// The variants (at least one, at most 65535).
        variants: Vec<String>,
    },
    /// At most `cap` entries, each a `pair` record `{ key: K, value: V }`
    /// (an earlier entry of the table), kept in key order: ints by value,
    /// strings bytewise, enums by variant. A map's value holds its pairs
    /// as a list's holds its elements, so reading one by position, and
    /// walking them, is a list's reading.
    Map {
        /// The record type of its entries, by table index.
        pair: u16,
        /// The most entries, fixed at compile time (1..=65535).
        cap: u16,
    },
}

impl TypeDef {
    /// The type that names entry `i` of a table, given the entry there.
    pub fn as_type(&self, i: u16) -> Type {
        match self {
            TypeDef::Record { .. } => Type::Record(i),
            TypeDef::List { .. } => Type::List(i),
            TypeDef::Enum { .. } => Type::Enum(i),
            TypeDef::Map { .. } => Type::Map(i),
        }
    }

    /// What a list or a map holds by position, and how many at most: a
    /// list's elements, a map's pairs.
    pub fn items(&self) -> Option<(Type, u16)> {
        match self {
            TypeDef::List { elem, cap } => Some((*elem, *cap)),
            TypeDef::Map { pair, cap } => Some((Type::Record(*pair), *cap)),
            _ => None,
        }
    }
}

/// A map's key and value types, from its pair record.
pub fn map_types(types: &[TypeDef], pair: u16) -> Option<(Type, Type)> {
    match types.get(pair as usize) {
        Some(TypeDef::Record { fields, .. }) if fields.len() == 2 => {
            Some((fields[0].1, fields[1].1))
        }
        _ => None,
    }
}

/// The most fields a record may have (a field index is one byte).
pub const MAX_FIELDS: usize = 255;

/// How a type is written in source, with the names the type table gives
/// composite types: `Pose`, `[Pose; 16]`, `Mode`.
pub fn type_name(types: &[TypeDef], t: Type) -> String {
    match t {
        Type::Record(i) | Type::Enum(i) => match types.get(i as usize) {
            Some(TypeDef::Record { name, .. } | TypeDef::Enum { name, .. }) => name.clone(),
            _ => format!("<type {i}>"),
        },
        Type::List(i) => match types.get(i as usize) {
            Some(TypeDef::List { elem, cap }) => format!("[{}; {cap}]", type_name(types, *elem)),
            _ => format!("<type {i}>"),
        },
        Type::Map(i) => match types.get(i as usize) {
            Some(TypeDef::Map { pair, cap }) => match map_types(types, *pair) {
                Some((k, v)) => format!(
                    "{{{}: {}; {cap}}}",
                    type_name(types, k),
                    type_name(types, v)
                ),
                None => format!("<type {i}>"),
            },
            _ => format!("<type {i}>"),
        },
        _ => t.name().to_string(),
    }
}

impl Type {
    /// The type named by `name` in source, if it is one.
    pub fn from_name(name: &str) -> Option<Type> {
        Some(match name {
            "int" => Type::Int,
            "float" => Type::Float,
            "bool" => Type::Bool,
            "string" => Type::String,
            "duration" => Type::Duration,
            _ => return None,
        })
    }

    /// The names a source file may use for a type, for "did you mean".
    pub const NAMES: [&'static str; 5] = ["int", "float", "bool", "string", "duration"];

    /// The name as written in source.
    pub fn name(self) -> &'static str {
        match self {
            Type::Unit => "()",
            Type::Int => "int",
            Type::Float => "float",
            Type::Bool => "bool",
            Type::String => "string",
            Type::Duration => "duration",
            Type::Record(_) => "record",
            Type::List(_) => "list",
            Type::Enum(_) => "enum",
            Type::Map(_) => "map",
        }
    }

    /// The type-table entry it refers to, for composite types.
    pub fn def(self) -> Option<u16> {
        match self {
            Type::Record(i) | Type::List(i) | Type::Enum(i) | Type::Map(i) => Some(i),
            _ => None,
        }
    }

    /// Whether its values are aggregates (`Value::Agg`): records, lists
    /// and maps.
    pub fn is_aggregate(self) -> bool {
        matches!(self, Type::Record(_) | Type::List(_) | Type::Map(_))
    }

    /// Whether it may key a map: ints, strings and enums.
    pub fn is_key(self) -> bool {
        matches!(self, Type::Int | Type::String | Type::Enum(_))
    }

    /// Whether `<`, `<=`, `>`, `>=` are defined on this type.
    pub fn is_ordered(self) -> bool {
        matches!(
            self,
            Type::Int | Type::Float | Type::String | Type::Duration
        )
    }
}

impl fmt::Display for Type {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    #[test]
    fn names_round_trip() {
        for n in Type::NAMES {
            assert_eq!(Type::from_name(n).unwrap().name(), n);
        }
        assert_eq!(Type::from_name("unit"), None);
        assert_eq!(Type::from_name("()"), None);
    }

    #[test]
    fn ordering_is_not_defined_on_bool() {
        assert!(!Type::Bool.is_ordered());
        assert!(Type::Duration.is_ordered());
    }
}
