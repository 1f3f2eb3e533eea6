//! The native table: one row per (name, parameter types) overload.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::natives::{self as n, NativeFn};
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
#[derive(Clone, Copy, Debug)]
pub struct NativeSig {
    /// The name used in source.
    pub name: &'static str,
    /// What it accepts.
    pub params: Params,
    /// What it returns.
    pub ret: Type,
    /// One line for `rpl` docs and hover text.
    pub doc: &'static str,
    /// The implementation.
    pub func: NativeFn,
    /// What the compiler may do besides calling it.
    pub role: Role,
}

/// What a native is to the compiler besides a call: read from its row,
/// so that no pass finds a native by its name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Only a call.
    Call,
    /// An instruction computes it in place of the call.
    Instr(Inline),
    /// The text of a value of its one parameter's type: what `log` writes
    /// for such a value.
    Text,
}

/// The natives an instruction computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inline {
    /// `Sqrt`.
    Sqrt,
    /// `IntToFloat`.
    IntToFloat,
}

impl core::fmt::Debug for NativeFn {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("NativeFn")
    }
}

macro_rules! natives {
    ($( $name:literal ( $($p:expr),* $(,)? ) -> $ret:expr, $f:path, $doc:literal $(=> $role:expr)?; )*) => {
        /// Every native, in dispatch order.
        pub static NATIVES: &[NativeSig] = &[
            $( NativeSig { name: $name, params: Params::Fixed(&[$($p),*]), ret: $ret, doc: $doc, func: NativeFn($f),
                role: { #[allow(unused_variables)] let r = Role::Call; $( let r = $role; )? r } }, )*
            NativeSig { name: "log", params: Params::Variadic, ret: Unit, func: NativeFn(n::log), role: Role::Call,
                doc: "Writes its arguments, separated by spaces, to the trace as a `log` record." },
        ];
    };
}

natives! {
    "abs"(Int) -> Int, n::abs_i, "Absolute value; faults on i64::MIN.";
    "abs"(Float) -> Float, n::abs_f, "Absolute value.";
    "abs"(Duration) -> Duration, n::abs_i, "Absolute value of a duration.";
    "min"(Int, Int) -> Int, n::min_i, "The smaller of two values.";
    "min"(Float, Float) -> Float, n::min_f, "The smaller of two values (IEEE minNum: a NaN loses).";
    "min"(Duration, Duration) -> Duration, n::min_i, "The shorter of two durations.";
    "max"(Int, Int) -> Int, n::max_i, "The larger of two values.";
    "max"(Float, Float) -> Float, n::max_f, "The larger of two values (IEEE maxNum: a NaN loses).";
    "max"(Duration, Duration) -> Duration, n::max_i, "The longer of two durations.";
    "clamp"(Int, Int, Int) -> Int, n::clamp_i, "clamp(x, lo, hi): x limited to [lo, hi]; faults if lo > hi.";
    "clamp"(Float, Float, Float) -> Float, n::clamp_f, "clamp(x, lo, hi): x limited to [lo, hi]; faults if lo > hi.";
    "clamp"(Duration, Duration, Duration) -> Duration, n::clamp_i, "clamp(x, lo, hi) on durations.";
    "sqrt"(Float) -> Float, n::sqrt, "Square root (libm)." => Role::Instr(Inline::Sqrt);
    "sin"(Float) -> Float, n::sin, "Sine of radians (libm).";
    "cos"(Float) -> Float, n::cos, "Cosine of radians (libm).";
    "tan"(Float) -> Float, n::tan, "Tangent of radians (libm).";
    "atan2"(Float, Float) -> Float, n::atan2, "atan2(y, x) in radians (libm).";
    "asin"(Float) -> Float, n::asin, "Arc sine in radians, in [-pi/2, pi/2]; NaN outside [-1, 1] (libm).";
    "acos"(Float) -> Float, n::acos, "Arc cosine in radians, in [0, pi]; NaN outside [-1, 1] (libm).";
    "atan"(Float) -> Float, n::atan, "Arc tangent in radians, in [-pi/2, pi/2] (libm).";
    "floor"(Float) -> Float, n::floor, "Largest integer value not above x.";
    "ceil"(Float) -> Float, n::ceil, "Smallest integer value not below x.";
    "round"(Float) -> Float, n::round, "Nearest integer value, halves away from zero.";
    "exp"(Float) -> Float, n::exp, "e to the power x (libm).";
    "ln"(Float) -> Float, n::ln, "Natural logarithm (libm).";
    "log10"(Float) -> Float, n::log10, "Base-10 logarithm (libm).";
    "pow"(Float, Float) -> Float, n::pow, "x to the power y (libm).";
    "hypot"(Float, Float) -> Float, n::hypot, "sqrt(x*x + y*y) without undue overflow (libm).";
    "int"(Float) -> Int, n::int_of_float, "Truncates toward zero; faults on NaN or out of range.";
    "int"(Str) -> Int, n::int_of_string, "Parses a decimal integer; faults if the text is not one.";
    "int"(Bool) -> Int, n::identity, "1 for true, 0 for false.";
    "float"(Int) -> Float, n::float_of_int, "The nearest float." => Role::Instr(Inline::IntToFloat);
    "float"(Str) -> Float, n::float_of_string, "Parses a decimal number; faults if the text is not one.";
    "string"(Int) -> Str, n::string_of_int, "Decimal text." => Role::Text;
    "string"(Float) -> Str, n::string_of_float, "Shortest text that reads back as the same float." => Role::Text;
    "string"(Bool) -> Str, n::string_of_bool, "`true` or `false`." => Role::Text;
    "string"(Str) -> Str, n::identity_str, "The text itself (what `format`'s `{}` writes for a string)." => Role::Text;
    "random"() -> Float, n::random, "A float in [0, 1) from the VM's generator, seeded by `Config::seed` (scenario `[run] seed`, `--seed`) and recorded, so a run replays.";
    "fixed"(Float, Int) -> Str, n::fixed, "fixed(x, n): x with n decimals (0 to 17), rounded to nearest on x's exact binary value, ties to even. What `format`'s `{:.N}` writes.";
    "string"(Duration) -> Str, n::string_of_duration, "The canonical form, as source writes it: `1h10min`, `1s500ms`, `250ms`." => Role::Text;
    "time_of_day"(Duration) -> Str, n::time_of_day, "A clock reading as `HH:MM:SS` (`.mmm` when not whole seconds), e.g. `time_of_day(clock())`; whole days wrap.";
    "secs"(Duration) -> Float, n::secs, "The duration in seconds.";
    "millis"(Duration) -> Int, n::millis, "The duration in whole milliseconds, truncated.";
    "seconds"(Float) -> Duration, n::seconds, "A duration of x seconds, rounded to the microsecond; faults on NaN or out of range.";
    "millis_to_duration"(Int) -> Duration, n::millis_to_duration, "A duration of n milliseconds; faults on overflow.";
    "len"(Str) -> Int, n::len, "Length in Unicode scalar values.";
    "contains"(Str, Str) -> Bool, n::contains, "Whether the first text contains the second.";
    "starts_with"(Str, Str) -> Bool, n::starts_with, "Whether the first text starts with the second.";
    "ends_with"(Str, Str) -> Bool, n::ends_with, "Whether the first text ends with the second.";
    "upper"(Str) -> Str, n::upper, "Upper case (Unicode).";
    "lower"(Str) -> Str, n::lower, "Lower case (Unicode).";
    "trim"(Str) -> Str, n::trim, "Without leading and trailing white space.";
    "substr"(Str, Int, Int) -> Str, n::substr, "substr(s, start, count) in Unicode scalar values, clamped to the text.";
    "now"() -> Duration, n::now, "Virtual time since tick 0.";
    "clock"() -> Duration, n::clock, "Virtual time of day since midnight (start time plus now()), modulo 24h.";
    "tick"() -> Int, n::tick, "The number of the current tick.";
    "period"() -> Duration, n::period, "The tick period: the virtual time one tick takes.";
    "instance"() -> Int, n::instance, "The instance of the behaviour whose body or hook runs (`$Go[8]`: 0 to 7), also in the functions they call; 0 for a behaviour without an instance bound, and in handlers and detectors.";
    "assert"(Bool, Str) -> Unit, n::assert, "Faults the running behaviour with the message when the condition is false.";
}

/// The standard library's named constants: a name, its value, one line of
/// doc. A program's own declarations shadow them.
pub static CONSTANTS: &[(&str, f64, &str)] = &[(
    "pi",
    core::f64::consts::PI,
    "The ratio of a circle's circumference to its diameter (the f64 nearest it).",
)];

/// The index of the constant called `name` in [`CONSTANTS`].
pub fn constant(name: &str) -> Option<u32> {
    CONSTANTS.iter().position(|c| c.0 == name).map(|i| i as u32)
}

/// The native that gives the text of a value of type `t` (`Role::Text`).
pub fn text_of(t: Type) -> Option<NativeId> {
    NATIVES
        .iter()
        .position(|s| s.role == Role::Text && matches!(s.params, Params::Fixed(p) if p == [t]))
        .map(|i| NativeId(i as u16))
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
    #[allow(unused_imports)]
    use crate::prelude::*;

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
    fn every_scalar_has_one_text_and_the_roles_fit_their_rows() {
        for t in [Int, Float, Bool, Str, Duration] {
            let id = text_of(t).unwrap_or_else(|| panic!("no text of {t:?}"));
            let s = &NATIVES[id.0 as usize];
            assert_eq!((s.name, s.ret), ("string", Str));
            assert!(matches!(s.params, Params::Fixed(p) if p == [t]), "{t:?}");
            let texts = NATIVES
                .iter()
                .filter(|s| {
                    s.role == Role::Text && matches!(s.params, Params::Fixed(p) if p == [t])
                })
                .count();
            assert_eq!(texts, 1, "{t:?}");
        }
        for s in NATIVES {
            if let Role::Instr(i) = s.role {
                let want: (&[Type], Type) = match i {
                    Inline::Sqrt => (&[Float], Float),
                    Inline::IntToFloat => (&[Int], Float),
                };
                assert_eq!(
                    (s.params, s.ret),
                    (Params::Fixed(want.0), want.1),
                    "{}",
                    s.name
                );
            }
        }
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

    /// Each implementation returns what its row declares: called on sample
    /// values of its parameter types, every fixed-arity native gives a
    /// value of its return type or a fault, never a value of another type.
    #[test]
    // It calls `sqrt`: libm's is inline assembly on x86, which Miri cannot run.
    #[cfg_attr(miri, ignore)]
    fn implementations_return_their_declared_type() {
        use crate::natives::{text_value, NativeCx};
        use rpl_bytecode::{StrMeter, Value};
        let samples = |t: Type| -> Vec<Value> {
            match t {
                Int | Duration => vec![Value::Int(0), Value::Int(3), Value::Int(-7)],
                Bool => vec![Value::Int(0), Value::Int(1)],
                Float => vec![
                    Value::Float(0.5),
                    Value::Float(-2.0),
                    Value::Float(f64::NAN),
                ],
                Str => vec![text_value(""), text_value("12"), text_value("Ab c")],
                // No native takes or gives a composite type.
                Unit | Type::Record(_) | Type::List(_) | Type::Enum(_) | Type::Map(_) => vec![],
            }
        };
        let meter = StrMeter::new(1 << 16);
        let rng = core::cell::Cell::new(0);
        let cx = NativeCx {
            tick: 3,
            now_us: 30_000,
            clock_us: 30_000,
            period_us: 10_000,
            instance: 0,
            meter: &meter,
            rng: &rng,
        };
        let mut calls = 0;
        for sig in NATIVES {
            let Params::Fixed(params) = sig.params else {
                continue;
            };
            // Every combination of the samples, first argument fastest.
            let lists: Vec<Vec<Value>> = params.iter().map(|&t| samples(t)).collect();
            let total: usize = lists.iter().map(Vec::len).product();
            for mut k in 0..total {
                let args: Vec<Value> = lists
                    .iter()
                    .map(|l| {
                        let v = l[k % l.len()].clone();
                        k /= l.len();
                        v
                    })
                    .collect();
                calls += 1;
                if let Ok(v) = (sig.func.0)(&args, &cx) {
                    let ok = if sig.ret == Unit {
                        true
                    } else {
                        v.fits(sig.ret)
                    };
                    assert!(
                        ok,
                        "{}{params:?} returned {v:?}, not {:?}",
                        sig.name, sig.ret
                    );
                }
            }
        }
        assert!(calls > 150, "{calls} calls");
    }
}
