//! The implementations of the natives. Each takes its arguments already
//! checked against its signature by the verifier; a value of the wrong
//! kind is still reported as a fault, never a panic.
//!
//! Transcendental functions come from the pure-Rust `libm`, so every
//! platform computes the same bits.
// Each native's contract is its row in `registry.rs` (name, signature,
// what it does) and `spec/`; the functions here only implement it.
#![allow(missing_docs)]
#[allow(unused_imports)]
use crate::prelude::*;

use rpl_bytecode::value::{dur_from_f64, Str, StrMeter, Value};
use rpl_bytecode::Type;

/// What a native can see of the VM.
pub struct NativeCx<'a> {
    /// The current tick number.
    pub tick: u64,
    /// Virtual time since tick 0, in microseconds.
    pub now_us: i64,
    /// Virtual time of day, in microseconds since midnight.
    pub clock_us: i64,
    /// The tick period, in microseconds.
    pub period_us: i64,
    /// The instance of the behaviour whose thread runs (`instance()`).
    pub instance: u16,
    /// Where new strings are charged.
    pub meter: &'a StrMeter,
    /// The state of `random()`'s generator (SplitMix64), seeded from
    /// `Config::seed`: the same seed gives the same numbers.
    pub rng: &'a core::cell::Cell<u64>,
}

/// Why a native call failed; it becomes a fault of the calling behaviour.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NativeFault {
    /// An integer result out of range.
    Overflow,
    /// A conversion that has no answer: `int("x")`, `int(NaN)`.
    Conversion(String),
    /// An argument outside the function's domain: `clamp(x, 2, 1)`.
    Domain(&'static str),
    /// A new string would pass the VM's string memory limit.
    StringLimit,
    /// `assert(false, message)`.
    Assert(String),
    /// An argument of the wrong kind (only a module that lies gets here).
    BadArgument,
}

/// A native's implementation.
#[derive(Clone, Copy)]
pub struct NativeFn(pub fn(&[Value], &NativeCx) -> Result<Value, NativeFault>);

type R = Result<Value, NativeFault>;

fn int(args: &[Value], i: usize) -> Result<i64, NativeFault> {
    match args.get(i) {
        Some(Value::Int(x)) => Ok(*x),
        _ => Err(NativeFault::BadArgument),
    }
}

fn float(args: &[Value], i: usize) -> Result<f64, NativeFault> {
    match args.get(i) {
        Some(Value::Float(x)) => Ok(*x),
        _ => Err(NativeFault::BadArgument),
    }
}

fn text(args: &[Value], i: usize) -> Result<&str, NativeFault> {
    match args.get(i) {
        Some(Value::Str(s)) => Ok(s.as_str()),
        _ => Err(NativeFault::BadArgument),
    }
}

fn string(cx: &NativeCx, s: impl Into<Box<str>>) -> R {
    cx.meter
        .make(s)
        .map(Value::Str)
        .ok_or(NativeFault::StringLimit)
}

fn f1(args: &[Value], f: fn(f64) -> f64) -> R {
    Ok(Value::Float(f(float(args, 0)?)))
}

fn f2(args: &[Value], f: fn(f64, f64) -> f64) -> R {
    Ok(Value::Float(f(float(args, 0)?, float(args, 1)?)))
}

pub fn abs_i(a: &[Value], _: &NativeCx) -> R {
    int(a, 0)?
        .checked_abs()
        .map(Value::Int)
        .ok_or(NativeFault::Overflow)
}
pub fn abs_f(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::fabs)
}
pub fn min_i(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(int(a, 0)?.min(int(a, 1)?)))
}
pub fn max_i(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(int(a, 0)?.max(int(a, 1)?)))
}
pub fn min_f(a: &[Value], _: &NativeCx) -> R {
    f2(a, libm::fmin)
}
pub fn max_f(a: &[Value], _: &NativeCx) -> R {
    f2(a, libm::fmax)
}
pub fn clamp_i(a: &[Value], _: &NativeCx) -> R {
    let (x, lo, hi) = (int(a, 0)?, int(a, 1)?, int(a, 2)?);
    if lo > hi {
        return Err(NativeFault::Domain(
            "clamp: the lower bound is above the upper bound",
        ));
    }
    Ok(Value::Int(x.clamp(lo, hi)))
}
pub fn clamp_f(a: &[Value], _: &NativeCx) -> R {
    let (x, lo, hi) = (float(a, 0)?, float(a, 1)?, float(a, 2)?);
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Err(NativeFault::Domain(
            "clamp: the bounds are NaN or the lower is above the upper",
        ));
    }
    // A NaN x stays NaN, as IEEE comparisons leave it.
    Ok(Value::Float(if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }))
}
pub fn sqrt(a: &[Value], _: &NativeCx) -> R {
    f1(a, rpl_bytecode::ops::sqrt)
}
pub fn sin(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::sin)
}
pub fn cos(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::cos)
}
pub fn tan(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::tan)
}
pub fn atan2(a: &[Value], _: &NativeCx) -> R {
    f2(a, libm::atan2)
}
pub fn asin(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::asin)
}
pub fn acos(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::acos)
}
pub fn atan(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::atan)
}
pub fn log10(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::log10)
}
pub fn floor(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::floor)
}
pub fn ceil(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::ceil)
}
pub fn round(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::round)
}
pub fn exp(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::exp)
}
pub fn ln(a: &[Value], _: &NativeCx) -> R {
    f1(a, libm::log)
}
pub fn pow(a: &[Value], _: &NativeCx) -> R {
    f2(a, libm::pow)
}
pub fn hypot(a: &[Value], _: &NativeCx) -> R {
    f2(a, libm::hypot)
}
pub fn identity(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(int(a, 0)?))
}
pub fn int_of_float(a: &[Value], _: &NativeCx) -> R {
    let x = float(a, 0)?;
    // -2^63 is exact; 2^63 is the first value past i64::MAX.
    if !(-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0).contains(&x) {
        return Err(NativeFault::Conversion(format!("int({x}) is out of range")));
    }
    Ok(Value::Int(x as i64))
}
pub fn int_of_string(a: &[Value], _: &NativeCx) -> R {
    let s = text(a, 0)?;
    s.trim()
        .parse::<i64>()
        .map(Value::Int)
        .map_err(|_| NativeFault::Conversion(format!("int({s:?}): not a decimal integer")))
}
pub fn float_of_int(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Float(rpl_bytecode::ops::int_to_float(int(a, 0)?)))
}
pub fn float_of_string(a: &[Value], _: &NativeCx) -> R {
    let s = text(a, 0)?;
    s.trim()
        .parse::<f64>()
        .map(Value::Float)
        .map_err(|_| NativeFault::Conversion(format!("float({s:?}): not a number")))
}
pub fn string_of_int(a: &[Value], cx: &NativeCx) -> R {
    string(cx, int(a, 0)?.to_string())
}
pub fn string_of_float(a: &[Value], cx: &NativeCx) -> R {
    string(
        cx,
        Value::Float(float(a, 0)?).display(Type::Float).to_string(),
    )
}
pub fn string_of_bool(a: &[Value], cx: &NativeCx) -> R {
    string(cx, if int(a, 0)? != 0 { "true" } else { "false" })
}
pub fn string_of_duration(a: &[Value], cx: &NativeCx) -> R {
    string(
        cx,
        Value::Int(int(a, 0)?).display(Type::Duration).to_string(),
    )
}
/// SplitMix64 (Steele, Lea, Flood 2014): one 64-bit step of a state that
/// only the VM advances, in call order, so a run and its replay agree.
pub fn random(_: &[Value], cx: &NativeCx) -> R {
    let s = cx.rng.get().wrapping_add(0x9E37_79B9_7F4A_7C15);
    cx.rng.set(s);
    let mut z = s;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    // The top 53 bits: a float in [0, 1), every value equally likely.
    Ok(Value::Float((z >> 11) as f64 / (1u64 << 53) as f64))
}
pub fn identity_str(a: &[Value], _: &NativeCx) -> R {
    a.first().cloned().ok_or(NativeFault::BadArgument)
}
pub fn fixed(a: &[Value], cx: &NativeCx) -> R {
    let x = float(a, 0)?;
    let n = int(a, 1)?;
    if !(0..=17).contains(&n) {
        return Err(NativeFault::Domain("fixed(x, n): n must be 0 to 17"));
    }
    string(cx, crate::fixed::fixed(x, n as u32))
}
pub fn time_of_day(a: &[Value], cx: &NativeCx) -> R {
    const DAY: i64 = 86_400_000_000;
    let us = int(a, 0)?.rem_euclid(DAY);
    let (h, m, s, ms) = (
        us / 3_600_000_000,
        us / 60_000_000 % 60,
        us / 1_000_000 % 60,
        us / 1_000 % 1_000,
    );
    let text = if us % 1_000_000 == 0 {
        format!("{h:02}:{m:02}:{s:02}")
    } else {
        format!("{h:02}:{m:02}:{s:02}.{ms:03}")
    };
    string(cx, text)
}
pub fn secs(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Float(int(a, 0)? as f64 / 1e6))
}
pub fn millis(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(int(a, 0)? / 1000))
}
pub fn seconds(a: &[Value], _: &NativeCx) -> R {
    let x = float(a, 0)?;
    dur_from_f64(x * 1e6)
        .map(Value::Int)
        .ok_or_else(|| NativeFault::Conversion(format!("seconds({x}) is out of range")))
}
pub fn millis_to_duration(a: &[Value], _: &NativeCx) -> R {
    int(a, 0)?
        .checked_mul(1000)
        .map(Value::Int)
        .ok_or(NativeFault::Overflow)
}
pub fn len(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(text(a, 0)?.chars().count() as i64))
}
pub fn contains(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(text(a, 0)?.contains(text(a, 1)?) as i64))
}
pub fn starts_with(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(text(a, 0)?.starts_with(text(a, 1)?) as i64))
}
pub fn ends_with(a: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(text(a, 0)?.ends_with(text(a, 1)?) as i64))
}
pub fn upper(a: &[Value], cx: &NativeCx) -> R {
    let s = text(a, 0)?;
    // Upper-casing can grow a string (ß -> SS); check before building it.
    if s.len().saturating_mul(3) > cx.meter.room() {
        return Err(NativeFault::StringLimit);
    }
    string(cx, s.to_uppercase())
}
pub fn lower(a: &[Value], cx: &NativeCx) -> R {
    let s = text(a, 0)?;
    if s.len().saturating_mul(3) > cx.meter.room() {
        return Err(NativeFault::StringLimit);
    }
    string(cx, s.to_lowercase())
}
pub fn trim(a: &[Value], cx: &NativeCx) -> R {
    string(cx, text(a, 0)?.trim())
}
pub fn substr(a: &[Value], cx: &NativeCx) -> R {
    let s = text(a, 0)?;
    let start = int(a, 1)?.max(0) as usize;
    let count = int(a, 2)?.max(0) as usize;
    let out: String = s.chars().skip(start).take(count).collect();
    string(cx, out)
}
pub fn now(_: &[Value], cx: &NativeCx) -> R {
    Ok(Value::Int(cx.now_us))
}
pub fn period(_: &[Value], cx: &NativeCx) -> R {
    Ok(Value::Int(cx.period_us))
}
pub fn instance(_: &[Value], cx: &NativeCx) -> R {
    Ok(Value::Int(cx.instance.into()))
}
pub fn clock(_: &[Value], cx: &NativeCx) -> R {
    Ok(Value::Int(cx.clock_us))
}
pub fn tick(_: &[Value], cx: &NativeCx) -> R {
    Ok(Value::Int(cx.tick.min(i64::MAX as u64) as i64))
}
pub fn assert(a: &[Value], _: &NativeCx) -> R {
    if int(a, 0)? != 0 {
        Ok(Value::Int(0))
    } else {
        Err(NativeFault::Assert(text(a, 1)?.to_owned()))
    }
}
/// `log` is the `Log` instruction; this row exists for its signature.
pub fn log(_: &[Value], _: &NativeCx) -> R {
    Ok(Value::Int(0))
}

/// An unmetered string value, for tests and hosts.
pub fn text_value(s: &str) -> Value {
    Value::Str(Str::unmetered(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lookup;
    #[allow(unused_imports)]
    use crate::prelude::*;
    use rpl_bytecode::Type::{Bool, Duration as D, Float as F, Int as I, String as S};

    fn call(name: &str, types: &[Type], args: &[Value]) -> R {
        let meter = StrMeter::new(64);
        let rng = core::cell::Cell::new(0);
        let cx = NativeCx {
            tick: 7,
            now_us: 1_500_000,
            clock_us: 9 * 3_600_000_000,
            period_us: 10_000,
            instance: 3,
            meter: &meter,
            rng: &rng,
        };
        let (_, sig) = lookup(name, types).unwrap_or_else(|| panic!("no {name}{types:?}"));
        (sig.func.0)(args, &cx)
    }

    fn fl(x: f64) -> Value {
        Value::Float(x)
    }

    #[test]
    fn instance_is_the_running_instance_and_period_the_tick() {
        assert_eq!(call("instance", &[], &[]), Ok(Value::Int(3)));
        assert_eq!(call("period", &[], &[]), Ok(Value::Int(10_000)));
    }

    #[test]
    // libm's `sqrt` is inline assembly on x86, which Miri cannot run.
    #[cfg_attr(miri, ignore)]
    fn math() {
        assert_eq!(call("abs", &[I], &[Value::Int(-3)]), Ok(Value::Int(3)));
        assert_eq!(
            call("abs", &[I], &[Value::Int(i64::MIN)]),
            Err(NativeFault::Overflow)
        );
        assert_eq!(call("abs", &[F], &[fl(-2.5)]), Ok(fl(2.5)));
        assert_eq!(
            call("abs", &[D], &[Value::Int(-1_000_000)]),
            Ok(Value::Int(1_000_000))
        );
        assert_eq!(
            call("min", &[I, I], &[Value::Int(2), Value::Int(-1)]),
            Ok(Value::Int(-1))
        );
        assert_eq!(call("max", &[F, F], &[fl(f64::NAN), fl(1.0)]), Ok(fl(1.0)));
        assert_eq!(call("min", &[F, F], &[fl(3.0), fl(f64::NAN)]), Ok(fl(3.0)));
        assert_eq!(
            call(
                "clamp",
                &[I, I, I],
                &[Value::Int(12), Value::Int(0), Value::Int(10)]
            ),
            Ok(Value::Int(10))
        );
        assert!(matches!(
            call(
                "clamp",
                &[I, I, I],
                &[Value::Int(1), Value::Int(5), Value::Int(0)]
            ),
            Err(NativeFault::Domain(_))
        ));
        assert_eq!(
            call("clamp", &[F, F, F], &[fl(-1.0), fl(0.0), fl(1.0)]),
            Ok(fl(0.0))
        );
        assert_eq!(
            call("sqrt", &[F], &[fl(2.0)]),
            Ok(fl(core::f64::consts::SQRT_2))
        );
        assert_eq!(call("floor", &[F], &[fl(-1.5)]), Ok(fl(-2.0)));
        assert_eq!(call("ceil", &[F], &[fl(-1.5)]), Ok(fl(-1.0)));
        assert_eq!(call("round", &[F], &[fl(2.5)]), Ok(fl(3.0)));
        assert_eq!(call("round", &[F], &[fl(-2.5)]), Ok(fl(-3.0)));
        assert_eq!(call("hypot", &[F, F], &[fl(3.0), fl(4.0)]), Ok(fl(5.0)));
        assert_eq!(call("pow", &[F, F], &[fl(2.0), fl(10.0)]), Ok(fl(1024.0)));
        assert_eq!(call("exp", &[F], &[fl(0.0)]), Ok(fl(1.0)));
        assert_eq!(call("ln", &[F], &[fl(1.0)]), Ok(fl(0.0)));
        assert_eq!(
            call("atan2", &[F, F], &[fl(1.0), fl(1.0)]),
            Ok(fl(core::f64::consts::FRAC_PI_4))
        );
        assert_eq!(call("tan", &[F], &[fl(0.0)]), Ok(fl(0.0)));
    }

    /// Bit patterns of libm results, pinned so that a change of maths
    /// library or platform cannot go unnoticed. They are what libm computes
    /// on every platform, not necessarily the correctly rounded value:
    /// `exp(1)` is one ulp above it (glibc gives ...769).
    /// SplitMix64's published first output for seed 0 is 0xE220A8397B1DCDAF:
    /// the generator is the standard one, the same on every platform.
    #[test]
    fn random_is_splitmix64() {
        let meter = StrMeter::new(64);
        let rng = core::cell::Cell::new(0);
        let cx = NativeCx {
            tick: 0,
            now_us: 0,
            clock_us: 0,
            period_us: 10_000,
            instance: 0,
            meter: &meter,
            rng: &rng,
        };
        let first = random(&[], &cx).unwrap();
        assert_eq!(
            first,
            Value::Float((0xE220_A839_7B1D_CDAFu64 >> 11) as f64 / (1u64 << 53) as f64)
        );
        assert_eq!(rng.get(), 0x9E37_79B9_7F4A_7C15);
        let second = random(&[], &cx).unwrap();
        assert_ne!(first, second);
    }

    #[test]
    fn transcendentals_are_bit_exact() {
        let bits = |name: &str, x: f64| match call(name, &[F], &[fl(x)]) {
            Ok(Value::Float(y)) => y.to_bits(),
            other => panic!("{other:?}"),
        };
        assert_eq!(bits("sin", 1.0), 0x3FEA_ED54_8F09_0CEE);
        assert_eq!(bits("cos", 1.0), 0x3FE1_4A28_0FB5_068C);
        assert_eq!(bits("exp", 1.0), 0x4005_BF0A_8B14_576A);
        assert_eq!(bits("ln", 10.0), 0x4002_6BB1_BBB5_5516);
        let tod = |us: i64| match call(
            "time_of_day",
            &[rpl_bytecode::Type::Duration],
            &[Value::Int(us)],
        ) {
            Ok(Value::Str(s)) => s.as_str().to_owned(),
            other => panic!("{other:?}"),
        };
        assert_eq!(tod(81_600_000_000), "22:40:00");
        assert_eq!(tod(81_600_250_000), "22:40:00.250");
        assert_eq!(tod(86_400_000_000 + 60_000_000), "00:01:00");
        assert_eq!(tod(-60_000_000), "23:59:00");
        assert_eq!(bits("asin", 0.5), 0x3FE0_C152_382D_7366);
        assert_eq!(bits("acos", 0.5), 0x3FF0_C152_382D_7366);
        assert_eq!(bits("atan", 1.0), 0x3FE9_21FB_5444_2D18);
        assert_eq!(bits("log10", 2.0), 0x3FD3_4413_509F_79FF);
        assert!(matches!(call("asin", &[F], &[fl(2.0)]), Ok(Value::Float(x)) if x.is_nan()));
    }

    #[test]
    fn conversions() {
        assert_eq!(call("int", &[F], &[fl(-2.9)]), Ok(Value::Int(-2)));
        assert!(matches!(
            call("int", &[F], &[fl(f64::NAN)]),
            Err(NativeFault::Conversion(_))
        ));
        assert!(matches!(
            call("int", &[F], &[fl(1e19)]),
            Err(NativeFault::Conversion(_))
        ));
        assert_eq!(call("int", &[S], &[text_value(" 42 ")]), Ok(Value::Int(42)));
        assert!(matches!(
            call("int", &[S], &[text_value("4x")]),
            Err(NativeFault::Conversion(_))
        ));
        assert_eq!(call("int", &[Bool], &[Value::Int(1)]), Ok(Value::Int(1)));
        assert_eq!(call("float", &[I], &[Value::Int(3)]), Ok(fl(3.0)));
        assert_eq!(call("float", &[S], &[text_value("2.5")]), Ok(fl(2.5)));
        assert_eq!(
            call("string", &[I], &[Value::Int(-7)]),
            Ok(text_value("-7"))
        );
        assert_eq!(call("string", &[F], &[fl(0.5)]), Ok(text_value("0.5")));
        assert_eq!(
            call("string", &[Bool], &[Value::Int(0)]),
            Ok(text_value("false"))
        );
        assert_eq!(
            call("string", &[D], &[Value::Int(1_500_000)]),
            Ok(text_value("1s500ms"))
        );
        assert_eq!(call("secs", &[D], &[Value::Int(1_500_000)]), Ok(fl(1.5)));
        assert_eq!(
            call("millis", &[D], &[Value::Int(1_999)]),
            Ok(Value::Int(1))
        );
        assert_eq!(call("seconds", &[F], &[fl(0.25)]), Ok(Value::Int(250_000)));
        assert!(matches!(
            call("seconds", &[F], &[fl(f64::INFINITY)]),
            Err(NativeFault::Conversion(_))
        ));
        assert_eq!(
            call("millis_to_duration", &[I], &[Value::Int(5)]),
            Ok(Value::Int(5_000))
        );
        assert_eq!(
            call("millis_to_duration", &[I], &[Value::Int(i64::MAX)]),
            Err(NativeFault::Overflow)
        );
    }

    #[test]
    fn strings() {
        assert_eq!(call("len", &[S], &[text_value("héllo")]), Ok(Value::Int(5)));
        assert_eq!(
            call(
                "contains",
                &[S, S],
                &[text_value("robot"), text_value("bo")]
            ),
            Ok(Value::Int(1))
        );
        assert_eq!(
            call(
                "starts_with",
                &[S, S],
                &[text_value("robot"), text_value("ro")]
            ),
            Ok(Value::Int(1))
        );
        assert_eq!(
            call(
                "ends_with",
                &[S, S],
                &[text_value("robot"), text_value("x")]
            ),
            Ok(Value::Int(0))
        );
        assert_eq!(
            call("upper", &[S], &[text_value("straße")]),
            Ok(text_value("STRASSE"))
        );
        assert_eq!(
            call("lower", &[S], &[text_value("ÀB")]),
            Ok(text_value("àb"))
        );
        assert_eq!(
            call("trim", &[S], &[text_value("  a b ")]),
            Ok(text_value("a b"))
        );
        assert_eq!(
            call(
                "substr",
                &[S, I, I],
                &[text_value("héllo"), Value::Int(1), Value::Int(3)]
            ),
            Ok(text_value("éll"))
        );
        assert_eq!(
            call(
                "substr",
                &[S, I, I],
                &[text_value("ab"), Value::Int(-4), Value::Int(99)]
            ),
            Ok(text_value("ab"))
        );
        let long = "x".repeat(100);
        assert_eq!(
            call("trim", &[S], &[text_value(&long)]),
            Err(NativeFault::StringLimit),
            "meter limit is 64"
        );
    }

    #[test]
    fn time_and_assert() {
        assert_eq!(call("now", &[], &[]), Ok(Value::Int(1_500_000)));
        assert_eq!(call("clock", &[], &[]), Ok(Value::Int(9 * 3_600_000_000)));
        assert_eq!(call("tick", &[], &[]), Ok(Value::Int(7)));
        assert_eq!(
            call("assert", &[Bool, S], &[Value::Int(1), text_value("ok")]),
            Ok(Value::Int(0))
        );
        assert_eq!(
            call("assert", &[Bool, S], &[Value::Int(0), text_value("bad")]),
            Err(NativeFault::Assert("bad".into()))
        );
    }

    #[test]
    fn wrong_kinds_fault_instead_of_panicking() {
        assert_eq!(
            call("sqrt", &[F], &[Value::Int(1)]),
            Err(NativeFault::BadArgument)
        );
        assert_eq!(call("len", &[S], &[]), Err(NativeFault::BadArgument));
    }
}
