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
        }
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
