//! Properties over generated programs: the serialized module runs exactly
//! as the in-memory one, and preempting a thread every N instructions
//! changes nothing it computes.

use proptest::prelude::*;
use rpl_bytecode::Value;
use rpl_vm::{verify, FaultKind, Instance, Limits, Linker, Outcome, Thread};

#[path = "../support/lang.rs"]
mod lang;
use lang::*;

/// A random well-typed function `main(a: int, b: int) -> int`.
fn expr() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        Just(E::A),
        Just(E::B),
        (0u8..3).prop_map(E::Var),
        any::<i16>().prop_map(|n| E::Lit(n.into())),
        any::<i32>().prop_map(E::Lit)
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (
                prop::sample::select(vec!["+", "-", "*", "/", "%"]),
                inner.clone(),
                inner.clone()
            )
                .prop_map(|(op, a, b)| E::Bin(op, Box::new(a), Box::new(b))),
            inner.prop_map(|e| E::Call(Box::new(e))),
        ]
    })
}

fn cond() -> impl Strategy<Value = C> {
    let leaf = prop_oneof![
        6 => (expr(), prop::sample::select(Cmp::ALL.to_vec()), -4i8..5).prop_map(|(e, c, k)| C::Cmp(e, c, k)),
        1 => any::<bool>().prop_map(C::Const),
    ];
    leaf.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| C::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| C::Or(Box::new(a), Box::new(b))),
            inner.prop_map(|a| C::Not(Box::new(a))),
        ]
    })
}

fn stmt() -> impl Strategy<Value = S> {
    prop_oneof![
        3 => (0u8..3, expr()).prop_map(|(v, e)| S::Set(v, e)),
        3 => (expr(), expr(), 0u8..3, expr()).prop_map(|(a, b, v, e)| S::If(a, b, v, e)),
        3 => (0u8..3, 0u8..12, expr()).prop_map(|(v, n, e)| S::Loop(v, n, e)),
        3 => (0u8..3, 0u8..3, expr()).prop_map(|(v, k, e)| S::Float(v, k, e)),
        2 => (0u8..3, expr(), expr()).prop_map(|(v, a, b)| S::Rec(v, a, b)),
        1 => (0u8..3, expr(), expr(), expr()).prop_map(|(v, a, b, k)| S::List(v, a, b, k)),
        2 => (0u8..3, expr()).prop_map(|(v, e)| S::Match(v, e)),
        2 => (
            expr(),
            prop_oneof![-5i8..6, Just(i8::MIN), Just(i8::MAX)],
            prop::sample::select(Cmp::ALL.to_vec()),
            0u8..3,
            expr()
        )
            .prop_map(|(a, k, cmp, v, e)| S::IfK(a, k, cmp, v, e)),
        2 => (0u8..3, 0u8..3, 0u8..6, expr()).prop_map(|(v, k, n, e)| S::FloatLoop(v, k, n, e)),
        2 => (0u8..3, 0u8..8, expr()).prop_map(|(v, n, e)| S::LoopIf(v, n, e)),
        2 => (0u8..3, 0u8..3, 0u8..6, expr()).prop_map(|(v, k, n, e)| S::FloatAcc(v, k, n, e)),
        2 => (
            0u8..3,
            prop::array::uniform4(prop_oneof![6 => -3i8..5, 1 => -8i8..9, 1 => Just(i8::MIN), 1 => Just(i8::MAX)]),
            any::<bool>(),
            expr()
        )
            .prop_map(|(v, k, els, e)| S::Chain(v, k, els, e)),
        1 => (cond(), 0u8..3, expr()).prop_map(|(c, v, e)| S::IfC(c, v, e)),
        1 => (0u8..3, cond()).prop_map(|(v, c)| S::WhileC(v, c)),
        2 => (0u8..3, expr(), prop::array::uniform3(-2i8..4), any::<bool>())
            .prop_map(|(v, e, k, m)| S::Nest(v, e, k, m)),
    ]
}

/// What a run computed: the value or the fault, and the instructions used.
#[derive(Debug, PartialEq)]
enum Result_ {
    Value(Option<Value>),
    /// The kind, where (function, pc), and the message.
    Fault(FaultKind, u32, u32, String),
}

/// More instructions than any generated program runs (its loops run at
/// most a dozen passes): past it, a miscompiled loop that never ends fails
/// the case instead of hanging the test.
const RUNAWAY: u64 = 1_000_000;

/// Runs `main` in runs of `slice` fuel, each given at most `RUNAWAY` at
/// once (as a behaviour is given its slice): an instruction whose work on
/// a list does not fit what is left of a run yields and runs first in the
/// next one, which, as a new tick's full slice would, gives it room; so the
/// slicing changes nothing.
fn run(program: &rpl_vm::Verified, args: &[Value], slice: u64) -> (Result_, u64) {
    let mut vm = Instance::new(program.clone(), Linker::new(), Limits::default()).expect("links");
    let f = program.module().func("main").expect("main");
    let mut t = Thread::new(program, f.0, args).expect("thread");
    let mut used = 0u64;
    let slice = slice.min(RUNAWAY);
    let mut stalled = false;
    loop {
        let given = if stalled { RUNAWAY - used } else { slice };
        let mut fuel = given;
        let out = vm.run_given(&mut t, &mut fuel, RUNAWAY);
        used += given - fuel;
        stalled = fuel == given;
        match out {
            Outcome::OutOfFuel if used < RUNAWAY => continue,
            Outcome::OutOfFuel => {
                panic!("ran past {RUNAWAY} instructions: a loop that does not end")
            }
            Outcome::Finished(v) => return (Result_::Value(v), used),
            Outcome::Faulted(f) => {
                let message = f.to_string();
                return (Result_::Fault(f.kind, f.func, f.pc, message), used);
            }
            other => panic!("main cannot block: {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn serialized_modules_run_like_in_memory_ones(body in prop::collection::vec(stmt(), 0..8), ret in expr(), a in any::<i32>(), b in any::<i32>()) {
        let src = program(&body, &ret);
        let module = rpl_compiler::compile(&src, "gen.rpl").unwrap_or_else(|d| panic!("{src}\n{d:?}")).module;
        let bytes = rpl_bytecode::encode(&module);
        let loaded = rpl_bytecode::decode(&bytes).expect("decodes");
        prop_assert_eq!(&loaded, &module);
        let direct = verify(module).expect("verifies");
        let reloaded = verify(loaded).expect("verifies after loading");
        let args = [Value::Int(a as i64), Value::Int(b as i64)];
        prop_assert_eq!(run(&direct, &args, u64::MAX), run(&reloaded, &args, u64::MAX));
    }

    #[test]
    fn preemption_every_n_instructions_changes_nothing(body in prop::collection::vec(stmt(), 0..8), ret in expr(), a in any::<i16>(), b in any::<i16>(), n in 1u64..50) {
        let src = program(&body, &ret);
        let module = rpl_compiler::compile(&src, "gen.rpl").unwrap_or_else(|d| panic!("{src}\n{d:?}")).module;
        let program = verify(module).expect("verifies");
        let args = [Value::Int(a as i64), Value::Int(b as i64)];
        let whole = run(&program, &args, u64::MAX);
        let sliced = run(&program, &args, n);
        prop_assert_eq!(whole, sliced);
    }
}

// ---------------------------------------------------------------- differential

fn vm_result(r: &Result_) -> RefResult {
    match r {
        Result_::Value(Some(Value::Int(x))) => RefResult::Value(*x),
        Result_::Fault(
            FaultKind::Overflow
            | FaultKind::DivisionByZero
            | FaultKind::Conversion(_)
            | FaultKind::IndexOutOfRange { .. },
            ..,
            message,
        ) => RefResult::Fault(message.clone()),
        other => panic!("unexpected VM result {other:?}"),
    }
}

/// Arguments, mostly small so that most programs return a value, with
/// the extremes of i64 now and then so that every fault stays reachable.
fn arg() -> impl Strategy<Value = i64> {
    prop_oneof![
        6 => -2000i64..2000,
        1 => -3i64..3,
        1 => any::<i64>(),
        1 => prop::sample::select(vec![i64::MIN, i64::MAX, i64::MIN + 1, 1 << 40]),
    ]
}

/// The program run three ways: compiled with `a` and `b` as parameters,
/// compiled with them as constants (so that the folder computes what it
/// can), and by the reference evaluator. Returns the three results.
fn three_ways(body: &[S], ret: &E, a: i64, b: i64) -> (RefResult, RefResult, RefResult, String) {
    let args = [Value::Int(a), Value::Int(b)];
    let src = program(body, ret);
    let module = rpl_compiler::compile(&src, "diff.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    let p = verify(module).expect("verifies");
    let runtime = vm_result(&run(&p, &args, u64::MAX).0);
    let folded_src = program_with(body, ret, Args::Consts(a, b));
    let module = rpl_compiler::compile(&folded_src, "diff.rpl")
        .unwrap_or_else(|d| panic!("{folded_src}\n{d:?}"))
        .module;
    let p = verify(module).expect("verifies");
    let folded = vm_result(&run(&p, &args, u64::MAX).0);
    let want = Reference { a, b, v: [1, a, b] }.run(body, ret);
    (runtime, folded, want, src)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// The compiled program, the same program with its arguments folded
    /// in as constants, and the reference evaluator agree on every value
    /// and every fault message (kind, function and line).
    #[test]
    fn compiled_code_agrees_with_the_reference_evaluator(body in prop::collection::vec(stmt(), 0..8), ret in expr(), a in arg(), b in arg()) {
        let (runtime, folded, want, src) = three_ways(&body, &ret, a, b);
        prop_assert_eq!(&runtime, &want, "{}\na = {}, b = {}", src, a, b);
        prop_assert_eq!(&folded, &want, "folded:\n{}\na = {}, b = {}", program_with(&body, &ret, Args::Consts(a, b)), a, b);
    }
}

/// The differential generator reaches what it claims to test: most cases
/// return a value, and each fault (overflow, division by zero, a failed
/// conversion, a fault inside the helper) occurs.
#[test]
fn the_differential_generator_reaches_values_and_every_fault() {
    use proptest::test_runner::{Config, TestRunner};
    // A fixed seed: the shares below are a property of the generator, not
    // of one draw (a random draw once gave 299 values in 600).
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: 600,
            ..Config::default()
        },
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let tally = std::cell::RefCell::new(std::collections::BTreeMap::<String, u32>::new());
    let strategy = (prop::collection::vec(stmt(), 0..8), expr(), arg(), arg());
    runner
        .run(&strategy, |(body, ret, a, b)| {
            let (runtime, _, want, _) = three_ways(&body, &ret, a, b);
            prop_assert_eq!(&runtime, &want);
            let key = match &want {
                RefResult::Value(_) => "value".to_owned(),
                RefResult::Fault(m) if m.contains("`helper`") => "fault in helper".to_owned(),
                RefResult::Fault(m) if m.starts_with("index ") => "index out of range".to_owned(),
                RefResult::Fault(m) => m
                    .split(" in `")
                    .next()
                    .unwrap_or("")
                    .split(':')
                    .next()
                    .unwrap_or("")
                    .to_owned(),
            };
            *tally.borrow_mut().entry(key).or_default() += 1;
            Ok(())
        })
        .expect("agrees");
    let t = tally.into_inner();
    let n: u32 = t.values().sum();
    let share = |k: &str| t.get(k).copied().unwrap_or(0) as f64 / n as f64;
    println!("{n} cases: {t:?}");
    assert!(share("value") >= 0.5, "{t:?}");
    for fault in [
        "integer overflow",
        "division by zero",
        "failed conversion",
        "fault in helper",
        "index out of range",
    ] {
        assert!(share(fault) >= 0.005, "{fault} is not reached: {t:?}");
    }
}

/// A loop head that faults is charged one instruction, as it is when the
/// main dispatch runs it (after a slice ended on the back edge). The
/// preemption proptest found the two paths one instruction apart.
#[test]
fn a_faulting_loop_head_costs_the_same_on_either_path() {
    let src =
        "fn main(a: int, b: int) -> int { let x = 1; for i in 0..5 { x = x * a; } return x + b; }";
    let module = rpl_compiler::compile(src, "head.rpl")
        .expect("compiles")
        .module;
    let program = verify(module).expect("verifies");
    let args = [Value::Int(1 << 40), Value::Int(0)];
    let whole = run(&program, &args, u64::MAX);
    assert!(
        matches!(whole.0, Result_::Fault(FaultKind::Overflow, ..)),
        "{whole:?}"
    );
    for n in 1..40 {
        assert_eq!(run(&program, &args, n), whole, "slices of {n}");
    }
}

/// Found by the differential fuzz target: an `if` whose condition folds to
/// true and whose body is empty, right after code ending in a jump (a
/// `match` arm, a `loop`), ran its `else` too, because the code generator
/// took the earlier jump for the end of the body. An empty `match` arm
/// fell into the next arm the same way.
#[test]
fn an_empty_branch_after_a_jump_does_not_fall_into_the_next() {
    let cases = [
        // loop's back jump, then an empty constant-true `if`.
        ("let x = a; loop { break; } if 1 < 2 { } else { x += 1; } return x;", 5, 5),
        // A match arm, then the same `if`.
        ("let x = a; match M::X { M::X => { x = x - 1; } _ => { } } if 1 < 2 { } else { x += 1; } return x;", 5, 4),
        // An empty arm must not fall into the next.
        ("let x = a; match M::Y { M::X => { x = 1; } M::Y => { } _ => { x = 9; } } return x;", 5, 5),
    ];
    for (body, a, want) in cases {
        let src = format!("enum M {{ X, Y, Z }}\nfn main(a: int, b: int) -> int {{ {body} }}");
        let module = rpl_compiler::compile(&src, "empty.rpl")
            .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
            .module;
        let program = verify(module).expect("verifies");
        let got = run(&program, &[Value::Int(a), Value::Int(0)], u64::MAX).0;
        assert_eq!(got, Result_::Value(Some(Value::Int(want))), "{src}");
    }
}
