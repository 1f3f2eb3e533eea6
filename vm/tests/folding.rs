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
    Fault(FaultKind),
}

fn got(r: Result<Option<Value>, CallError>) -> Got {
    match r {
        Ok(Some(Value::Int(x))) => Got::Int(x),
        Ok(Some(Value::Float(x))) => Got::Float(x.to_bits()),
        Err(CallError::Fault(f)) => Got::Fault(f.kind),
        other => panic!("unexpected result {other:?}"),
    }
}

/// Compiles `folded` (constants only) next to `runtime(a, b)` with the same
/// operator, and checks the constant one really was folded.
fn pair(ty: &str, a: &str, op: &str, b: &str) -> (Instance, bool) {
    let src = format!(
        "fn folded() -> {ty} {{ return {a} {op} {b}; }}\n\
         fn runtime(a: {ty}, b: {ty}) -> {ty} {{ return a {op} b; }}"
    );
    let module = rpl_compiler::compile(&src, "fold.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    let f = module.func("folded").expect("folded");
    let straight = module.funcs[f as usize].code.len() <= 2;
    let program = verify(module).expect("verifies");
    (
        Instance::new(program, Linker::new(), Limits::default()).expect("links"),
        straight,
    )
}

#[test]
fn folded_int_arithmetic_equals_run_time_arithmetic() {
    let mut folded_count = 0;
    for op in INT_OPS {
        for a in INTS {
            for b in INTS {
                let (mut vm, straight) = pair("int", &lit(a), op, &lit(b));
                let at_compile = got(vm.call("folded", &[]));
                let at_run = got(vm.call("runtime", &[Value::Int(a), Value::Int(b)]));
                assert_eq!(at_compile, at_run, "{a} {op} {b}");
                if !matches!(at_run, Got::Fault(_)) {
                    assert!(straight, "{a} {op} {b} was not folded");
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
                let (mut vm, straight) = pair("float", &flit(a), op, &flit(b));
                let at_compile = got(vm.call("folded", &[]));
                let at_run = got(vm.call("runtime", &[Value::Float(a), Value::Float(b)]));
                assert_eq!(at_compile, at_run, "{a:?} {op} {b:?}");
                assert!(straight, "{a:?} {op} {b:?} was not folded");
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
        let src = format!("fn f() -> int {{ return {e}; }}");
        let module = rpl_compiler::compile(&src, "fold.rpl")
            .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
            .module;
        let mut vm = Instance::new(
            verify(module).expect("verifies"),
            Linker::new(),
            Limits::default(),
        )
        .expect("links");
        assert_eq!(got(vm.call("f", &[])), Got::Int(want), "{e}");
    }
    let src = "fn f() -> float { return 7.5 % (-2.0); } fn g() -> float { return 1.5 - 4.0; }";
    let module = rpl_compiler::compile(src, "fold.rpl")
        .expect("compiles")
        .module;
    let mut vm = Instance::new(
        verify(module).expect("verifies"),
        Linker::new(),
        Limits::default(),
    )
    .expect("links");
    assert_eq!(got(vm.call("f", &[])), Got::Float(1.5f64.to_bits()));
    assert_eq!(got(vm.call("g", &[])), Got::Float((-2.5f64).to_bits()));
}
