//! Runtime values.
//!
//! RPL is statically typed, so a value needs no type tag for the program's
//! sake; the tag is there so that the VM stays memory-safe even if a module
//! lies about its types, turning a confusion into a fault. Booleans are the
//! integers 0 and 1; durations are integer microseconds.

use std::fmt;
use std::rc::Rc;

/// A value in a register, a global, a constant or an event argument.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `int`, `bool` (0 or 1) and `duration` (microseconds).
    Int(i64),
    Float(f64),
    Str(Rc<str>),
}

impl Value {
    /// The zero value of a type: `0`, `0.0`, `false`, `""`, `0s`.
    pub fn zero(ty: crate::Type) -> Value {
        match ty {
            crate::Type::Float => Value::Float(0.0),
            crate::Type::String => Value::Str(Rc::from("")),
            _ => Value::Int(0),
        }
    }

    /// Whether this value can have static type `ty`.
    pub fn fits(&self, ty: crate::Type) -> bool {
        use crate::Type;
        match self {
            Value::Int(i) => match ty {
                Type::Int | Type::Duration => true,
                Type::Bool => *i == 0 || *i == 1,
                _ => false,
            },
            Value::Float(_) => ty == Type::Float,
            Value::Str(_) => ty == Type::String,
        }
    }

    /// The value as it reads in a trace or a log line, given its type.
    pub fn display(&self, ty: crate::Type) -> Display<'_> {
        Display { value: self, ty }
    }
}

impl Default for Value {
    fn default() -> Self {
        Value::Int(0)
    }
}

/// Formats a value by its static type: `true`, `1.5s`, `0.25`.
pub struct Display<'a> {
    value: &'a Value,
    ty: crate::Type,
}

impl fmt::Display for Display<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use crate::Type;
        match (self.value, self.ty) {
            (Value::Int(i), Type::Bool) => f.write_str(if *i != 0 { "true" } else { "false" }),
            (Value::Int(us), Type::Duration) => fmt_duration(*us, f),
            (Value::Int(i), _) => write!(f, "{i}"),
            (Value::Float(x), _) => fmt_float(*x, f),
            (Value::Str(s), _) => f.write_str(s),
        }
    }
}

/// Floats print as the shortest text that reads back as the same number,
/// always with a `.` or exponent so that they read as floats.
pub fn fmt_float(x: f64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e16 {
        write!(f, "{x:.1}")
    } else {
        write!(f, "{x}")
    }
}

/// `1.5s`, `2min`, `250ms`, `7us`: whole hours or minutes when exact,
/// else seconds with a fraction from one second up, else milliseconds or
/// microseconds.
pub fn fmt_duration(us: i64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    let sign = if us < 0 { "-" } else { "" };
    let a = us.unsigned_abs();
    match a {
        0 => f.write_str("0s"),
        a if a % 3_600_000_000 == 0 => write!(f, "{sign}{}h", a / 3_600_000_000),
        a if a % 60_000_000 == 0 => write!(f, "{sign}{}min", a / 60_000_000),
        a if a >= 1_000_000 => {
            let frac = format!("{:06}", a % 1_000_000);
            let frac = frac.trim_end_matches('0');
            if frac.is_empty() {
                write!(f, "{sign}{}s", a / 1_000_000)
            } else {
                write!(f, "{sign}{}.{frac}s", a / 1_000_000)
            }
        }
        a if a % 1_000 == 0 => write!(f, "{sign}{}ms", a / 1_000),
        a => write!(f, "{sign}{a}us"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Type;

    #[test]
    fn a_value_is_three_words() {
        // A tag and an `Rc<str>` (pointer and length).
        assert_eq!(std::mem::size_of::<Value>(), 24);
    }

    #[test]
    fn display_follows_the_static_type() {
        assert_eq!(Value::Int(1).display(Type::Bool).to_string(), "true");
        assert_eq!(Value::Int(1_500_000).display(Type::Duration).to_string(), "1.5s");
        assert_eq!(Value::Int(120_000_000).display(Type::Duration).to_string(), "2min");
        assert_eq!(Value::Int(250_000).display(Type::Duration).to_string(), "250ms");
        assert_eq!(Value::Int(7).display(Type::Duration).to_string(), "7us");
        assert_eq!(Value::Int(-1_000_001).display(Type::Duration).to_string(), "-1.000001s");
        assert_eq!(Value::Int(90_000_000).display(Type::Duration).to_string(), "90s");
        assert_eq!(Value::Int(7_200_000_000).display(Type::Duration).to_string(), "2h");
        assert_eq!(Value::Float(2.0).display(Type::Float).to_string(), "2.0");
        assert_eq!(Value::Float(0.1).display(Type::Float).to_string(), "0.1");
        assert_eq!(Value::Float(f64::NAN).display(Type::Float).to_string(), "NaN");
    }

    #[test]
    fn zero_values_fit_their_types() {
        for t in [Type::Int, Type::Float, Type::Bool, Type::String, Type::Duration] {
            assert!(Value::zero(t).fits(t));
        }
        assert!(!Value::Int(2).fits(Type::Bool));
    }
}
