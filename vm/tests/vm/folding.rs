//! Constant folding computes what the VM computes: every operator on a grid
//! of operands (signs, zero, the edges of i64), folded at compile time and
//! evaluated at run time, gives the same value or the same fault. A few
//! rows are also pinned to the values `spec/semantics.md` gives, so that
//! the two sides cannot agree on a wrong answer.

use rpl_bytecode::Value;
use rpl_vm::{verify, CallError, FaultKind, Instance, Limits, Linker};

const INTS: [i64; 11] = [0, 1, -1, 2, 3, -3, 7, -7, 1 << 40, i64::MAX, i64::MIN + 1];
const FLOATS: [f64; 8] = [0.0, -0.0, 1.5, -2.0, 7.25, -7.25, 1e300, 3.0];
const INT_OPS: [&str; 5] = ["+", "-", "*", "/", "%"];

/// An int literal as RPL writes it (negatives through unary minus).
fn lit(x: i64) -> String {
    if x < 0 {
        format!("(-{})", x.unsigned_abs())
    } else {
        format!("{x}")
    }
}

fn flit(x: f64) -> String {
    let s = format!("{:?}", x.abs());
    if x.is_sign_negative() {
        format!("(-{s})")
    } else {
        s
    }
}

/// What a call gave: a value's bits or a fault kind.
#[derive(Debug, PartialEq)]
enum Got {
    Int(i64),
    Float(u64),
    Str(String),
    Fault(FaultKind),
}

fn got(r: Result<Option<Value>, CallError>) -> Got {
    match r {
        Ok(Some(Value::Int(x))) => Got::Int(x),
        Ok(Some(Value::Float(x))) => Got::Float(x.to_bits()),
        Ok(Some(Value::Str(x))) => Got::Str(x.as_str().to_owned()),
        Err(CallError::Fault(f)) => Got::Fault(f.kind),
        other => panic!("unexpected result {other:?}"),
    }
}

/// A program compiled, verified and linked, ready for direct calls.
fn instance(src: &str) -> Instance {
    let module = rpl_compiler::compile(src, "fold.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    Instance::new(
        verify(module).expect("verifies"),
        Linker::new(),
        Limits::default(),
    )
    .expect("links")
}

#[test]
fn folded_int_arithmetic_equals_run_time_arithmetic() {
    let mut folded_count = 0;
    for op in INT_OPS {
        for a in INTS {
            for b in INTS {
                if !matches!(agree("int", &int(a), op, &int(b)), Got::Fault(_)) {
                    folded_count += 1;
                }
            }
        }
    }
    assert!(folded_count > 400, "only {folded_count} cases folded");
}

#[test]
fn folded_float_arithmetic_equals_run_time_arithmetic() {
    for op in INT_OPS {
        for a in FLOATS {
            for b in FLOATS {
                agree("float", &float(a), op, &float(b));
            }
        }
    }
}

/// The values themselves, from the semantics: `%` takes the sign of the
/// dividend (truncated division), `-` is left minus right.
#[test]
fn folded_values_are_the_specified_ones() {
    let cases: [(&str, i64); 10] = [
        ("7 % (-3)", 1),
        ("(-7) % 3", -1),
        ("(-7) % (-3)", -1),
        ("7 % 3", 1),
        ("5 - 8", -3),
        ("8 - 5", 3),
        ("0 - 1", -1),
        ("(-7) / 2", -3),
        ("7 / (-2)", -3),
        ("2 - 3 - 4", -5),
    ];
    for (e, want) in cases {
        let mut vm = instance(&format!("fn f() -> int {{ return {e}; }}"));
        assert_eq!(got(vm.call("f", &[])), Got::Int(want), "{e}");
    }
    let mut vm =
        instance("fn f() -> float { return 7.5 % (-2.0); } fn g() -> float { return 1.5 - 4.0; }");
    assert_eq!(got(vm.call("f", &[])), Got::Float(1.5f64.to_bits()));
    assert_eq!(got(vm.call("g", &[])), Got::Float((-2.5f64).to_bits()));
}

/// An operand: its type, its literal text, and its value at run time.
struct Opd {
    ty: &'static str,
    text: String,
    value: Value,
}

fn int(x: i64) -> Opd {
    Opd {
        ty: "int",
        text: lit(x),
        value: Value::Int(x),
    }
}
fn float(x: f64) -> Opd {
    Opd {
        ty: "float",
        text: flit(x),
        value: Value::Float(x),
    }
}
fn string(x: &str) -> Opd {
    Opd {
        ty: "string",
        text: format!("{x:?}"),
        value: Value::from(x),
    }
}
fn dur(us: i64) -> Opd {
    Opd {
        ty: "duration",
        text: dlit(us),
        value: Value::Int(us),
    }
}
fn boolean(x: bool) -> Opd {
    Opd {
        ty: "bool",
        text: x.to_string(),
        value: Value::Int(x as i64),
    }
}

/// `a op b` compiled on constants (`folded()`, which must fold to a
/// constant unless it faults) and on parameters (`runtime(a, b)`): both
/// must give the same.
fn agree(ret: &str, a: &Opd, op: &str, b: &Opd) -> Got {
    let (ta, tb, x, y) = (a.ty, b.ty, &a.text, &b.text);
    let src = format!(
        "fn folded() -> {ret} {{ return {x} {op} {y}; }}\n\
         fn runtime(a: {ta}, b: {tb}) -> {ret} {{ return a {op} b; }}"
    );
    let mut vm = instance(&src);
    let m = vm.program().module();
    let straight = m.funcs[m.func("folded").expect("folded").ix()].code.len() <= 2;
    let at_compile = got(vm.call("folded", &[]));
    let at_run = got(vm.call("runtime", &[a.value.clone(), b.value.clone()]));
    assert_eq!(at_compile, at_run, "{src}");
    if !matches!(at_run, Got::Fault(_)) {
        assert!(straight, "{src}: not folded");
    }
    at_run
}

/// Comparisons, logic, strings, durations and unary operators fold as
/// they run.
#[test]
fn folded_comparisons_logic_strings_and_durations_equal_run_time() {
    for op in ["==", "!=", "<", "<=", ">", ">="] {
        for a in INTS {
            for b in [0, 1, -1, 7, i64::MAX] {
                agree("bool", &int(a), op, &int(b));
            }
        }
        for a in FLOATS {
            for b in FLOATS {
                agree("bool", &float(a), op, &float(b));
            }
        }
        for a in ["", "a", "ab", "b"] {
            for b in ["", "a", "ab", "b"] {
                agree("bool", &string(a), op, &string(b));
            }
        }
        for (a, b) in [(1_500_000, 2_000_000), (2_000_000, 2_000_000), (-1, 1)] {
            agree("bool", &dur(a), op, &dur(b));
        }
    }
    for op in ["&&", "||", "==", "!="] {
        for a in [false, true] {
            for b in [false, true] {
                agree("bool", &boolean(a), op, &boolean(b));
            }
        }
    }
    assert_eq!(
        agree("string", &string("ro"), "+", &string("bot")),
        Got::Str("robot".into())
    );
    // Durations: with durations, and scaled by floats.
    let d = [0i64, 1, 1_500_000, -2_000_000, 3_600_000_000];
    for a in d {
        for b in d {
            for op in ["+", "-", "%"] {
                agree("duration", &dur(a), op, &dur(b));
            }
            agree("float", &dur(a), "/", &dur(b));
        }
        for n in [1, -3, 7, 0] {
            agree("duration", &dur(a), "/", &int(n));
            agree("duration", &dur(a), "*", &int(n));
            agree("duration", &int(n), "*", &dur(a));
        }
        for f in [0.5, -2.0, 1e300, 0.0] {
            agree("duration", &dur(a), "*", &float(f));
            agree("duration", &dur(a), "/", &float(f));
            agree("duration", &float(f), "*", &dur(a));
        }
    }
    // Unary operators, pinned to their values.
    for (ty, src, want) in [
        ("int", "-(7)", Got::Int(-7)),
        ("int", "-(-(7))", Got::Int(7)),
        ("float", "-(2.5)", Got::Float((-2.5f64).to_bits())),
        ("duration", "-(1500ms)", Got::Int(-1_500_000)),
        ("bool", "!true", Got::Int(0)),
        ("bool", "!false", Got::Int(1)),
        ("bool", "!(1 < 2)", Got::Int(0)),
        // Integer literals where a float is wanted are floats.
        ("float", "2", Got::Float(2.0f64.to_bits())),
        ("float", "1.5 + 2", Got::Float(3.5f64.to_bits())),
        ("float", "7 / 2", Got::Float(3.5f64.to_bits())),
        ("duration", "10s / 4", Got::Int(2_500_000)),
        ("float", "10s / 4s", Got::Float(2.5f64.to_bits())),
    ] {
        let prog = format!("fn f() -> {ty} {{ return {src}; }}");
        let mut vm = instance(&prog);
        assert!(
            vm.program().module().funcs[0].code.len() <= 2,
            "{prog}: not folded"
        );
        assert_eq!(got(vm.call("f", &[])), want, "{prog}");
    }
}

/// A duration literal in microseconds, as RPL writes it.
fn dlit(us: i64) -> String {
    if us < 0 {
        format!("(-{}ms)", format_ms(us.unsigned_abs()))
    } else {
        format!("{}ms", format_ms(us as u64))
    }
}

fn format_ms(us: u64) -> String {
    if us % 1000 == 0 {
        format!("{}", us / 1000)
    } else {
        format!("{}.{:03}", us / 1000, us % 1000)
    }
}

/// `if x < y` on floats compiles to one fused jump (`JmpNotLtF`, or
/// `JmpLtF` under `||`), which keeps IEEE's answer for a NaN: false, so
/// `!(x < y)` holds; and `x > y` is `y < x` the same way.
#[test]
fn fused_float_branches_keep_nan_false() {
    let src = "fn lt(x: float, y: float) -> int { if x < y { return 1; } return 0; }
        fn gt(x: float, y: float) -> int { if x > y { return 1; } return 0; }
        fn not_lt(x: float, y: float) -> int { if !(x < y) { return 1; } return 0; }
        fn either(x: float, y: float) -> int { if x < y || y < x { return 1; } return 0; }";
    let module = rpl_compiler::compile(src, "f.rpl")
        .expect("compiles")
        .module;
    let listing = rpl_bytecode::disasm::disassemble(&module);
    assert!(
        listing.contains("JmpNotLtF") && listing.contains("JmpLtF "),
        "{listing}"
    );
    assert!(!listing.contains(" LtF "), "every compare fused: {listing}");
    let mut vm = instance(src);
    let nan = f64::NAN;
    for (f, x, y, want) in [
        ("lt", 1.0, 2.0, 1),
        ("lt", 2.0, 2.0, 0),
        ("lt", nan, 2.0, 0),
        ("gt", 3.0, 2.0, 1),
        ("gt", 2.0, nan, 0),
        ("not_lt", nan, 1.0, 1),
        ("not_lt", 0.0, 1.0, 0),
        ("either", 1.0, 2.0, 1),
        ("either", 2.0, 2.0, 0),
        ("either", nan, nan, 0),
    ] {
        let got = vm.call(f, &[Value::Float(x), Value::Float(y)]);
        assert_eq!(got, Ok(Some(Value::Int(want))), "{f}({x}, {y})");
    }
}
