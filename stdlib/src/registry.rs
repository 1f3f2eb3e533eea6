//! The native table: one row per (name, parameter types) overload.

use rpl_bytecode::Type::{self, Bool, Duration, Float, Int, String as Str, Unit};

/// The index of a native in [`NATIVES`]; stable within a format version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NativeId(pub u16);

/// The parameters a native accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Params {
    /// Exactly these types, in order.
    Fixed(&'static [Type]),
    /// Any number of values of any type (used by `log`).
    Variadic,
}

/// One overload of a native.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NativeSig {
    /// The name used in source.
    pub name: &'static str,
    /// What it accepts.
    pub params: Params,
    /// What it returns.
    pub ret: Type,
    /// One line for `rpl` docs and hover text.
    pub doc: &'static str,
}

macro_rules! natives {
    ($( $name:literal ( $($p:expr),* $(,)? ) -> $ret:expr, $doc:literal; )*) => {
        /// Every native, in dispatch order.
        pub static NATIVES: &[NativeSig] = &[
            $( NativeSig { name: $name, params: Params::Fixed(&[$($p),*]), ret: $ret, doc: $doc }, )*
            NativeSig { name: "log", params: Params::Variadic, ret: Unit,
                doc: "Writes its arguments, separated by spaces, to the trace as a `log` record." },
        ];
    };
}

natives! {
    "abs"(Int) -> Int, "Absolute value; faults on i64::MIN.";
    "abs"(Float) -> Float, "Absolute value.";
    "abs"(Duration) -> Duration, "Absolute value of a duration.";
    "min"(Int, Int) -> Int, "The smaller of two values.";
    "min"(Float, Float) -> Float, "The smaller of two values (IEEE minNum: a NaN loses).";
    "min"(Duration, Duration) -> Duration, "The shorter of two durations.";
    "max"(Int, Int) -> Int, "The larger of two values.";
    "max"(Float, Float) -> Float, "The larger of two values (IEEE maxNum: a NaN loses).";
    "max"(Duration, Duration) -> Duration, "The longer of two durations.";
    "clamp"(Int, Int, Int) -> Int, "clamp(x, lo, hi): x limited to [lo, hi]; faults if lo > hi.";
    "clamp"(Float, Float, Float) -> Float, "clamp(x, lo, hi): x limited to [lo, hi]; faults if lo > hi.";
    "clamp"(Duration, Duration, Duration) -> Duration, "clamp(x, lo, hi) on durations.";
    "sqrt"(Float) -> Float, "Square root (libm).";
    "sin"(Float) -> Float, "Sine of radians (libm).";
    "cos"(Float) -> Float, "Cosine of radians (libm).";
    "tan"(Float) -> Float, "Tangent of radians (libm).";
    "atan2"(Float, Float) -> Float, "atan2(y, x) in radians (libm).";
    "floor"(Float) -> Float, "Largest integer value not above x.";
    "ceil"(Float) -> Float, "Smallest integer value not below x.";
    "round"(Float) -> Float, "Nearest integer value, halves away from zero.";
    "exp"(Float) -> Float, "e to the power x (libm).";
    "ln"(Float) -> Float, "Natural logarithm (libm).";
    "pow"(Float, Float) -> Float, "x to the power y (libm).";
    "hypot"(Float, Float) -> Float, "sqrt(x*x + y*y) without undue overflow (libm).";
    "int"(Float) -> Int, "Truncates toward zero; faults on NaN or out of range.";
    "int"(Str) -> Int, "Parses a decimal integer; faults if the text is not one.";
    "int"(Bool) -> Int, "1 for true, 0 for false.";
    "float"(Int) -> Float, "The nearest float.";
    "float"(Str) -> Float, "Parses a decimal number; faults if the text is not one.";
    "string"(Int) -> Str, "Decimal text.";
    "string"(Float) -> Str, "Shortest text that reads back as the same float.";
    "string"(Bool) -> Str, "`true` or `false`.";
    "string"(Duration) -> Str, "Text such as `1.5s` or `2min`.";
    "secs"(Duration) -> Float, "The duration in seconds.";
    "millis"(Duration) -> Int, "The duration in whole milliseconds, truncated.";
    "seconds"(Float) -> Duration, "A duration of x seconds, rounded to the microsecond; faults on NaN or out of range.";
    "millis_to_duration"(Int) -> Duration, "A duration of n milliseconds; faults on overflow.";
    "len"(Str) -> Int, "Length in Unicode scalar values.";
    "contains"(Str, Str) -> Bool, "Whether the first text contains the second.";
    "starts_with"(Str, Str) -> Bool, "Whether the first text starts with the second.";
    "ends_with"(Str, Str) -> Bool, "Whether the first text ends with the second.";
    "upper"(Str) -> Str, "Upper case (Unicode).";
    "lower"(Str) -> Str, "Lower case (Unicode).";
    "trim"(Str) -> Str, "Without leading and trailing white space.";
    "substr"(Str, Int, Int) -> Str, "substr(s, start, count) in Unicode scalar values, clamped to the text.";
    "now"() -> Duration, "Virtual time since tick 0.";
    "clock"() -> Duration, "Virtual time of day since midnight (start time plus now()), modulo 24h.";
    "tick"() -> Int, "The number of the current tick.";
    "assert"(Bool, Str) -> Unit, "Faults the running behaviour with the message when the condition is false.";
}

/// Every overload of `name`, with its id.
pub fn overloads(name: &str) -> impl Iterator<Item = (NativeId, &'static NativeSig)> + '_ {
    NATIVES
        .iter()
        .enumerate()
        .filter(move |(_, s)| s.name == name)
        .map(|(i, s)| (NativeId(i as u16), s))
}

/// The overload of `name` whose parameters are exactly `args`.
pub fn lookup(name: &str, args: &[Type]) -> Option<(NativeId, &'static NativeSig)> {
    overloads(name).find(|(_, s)| match s.params {
        Params::Fixed(p) => p == args,
        Params::Variadic => true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overloads_resolve_by_parameter_types() {
        let (a, s) = lookup("abs", &[Int]).unwrap();
        let (b, t) = lookup("abs", &[Float]).unwrap();
        assert_ne!(a, b);
        assert_eq!(s.ret, Int);
        assert_eq!(t.ret, Float);
        assert!(lookup("abs", &[Bool]).is_none());
        assert!(lookup("nope", &[]).is_none());
    }

    #[test]
    fn log_takes_anything() {
        assert!(lookup("log", &[]).is_some());
        assert!(lookup("log", &[Int, Str, Duration]).is_some());
    }

    #[test]
    fn no_two_rows_share_a_signature() {
        for (i, a) in NATIVES.iter().enumerate() {
            for b in &NATIVES[i + 1..] {
                assert!(
                    !(a.name == b.name && a.params == b.params),
                    "duplicate native {}",
                    a.name
                );
            }
        }
    }

    #[test]
    fn table_fits_the_id_width() {
        assert!(NATIVES.len() < u16::MAX as usize);
    }
}
