//! Properties over generated programs: the serialized module runs exactly
//! as the in-memory one, and preempting a thread every N instructions
//! changes nothing it computes.

use proptest::prelude::*;
use rpl_bytecode::Value;
use rpl_vm::{verify, FaultKind, Instance, Limits, Linker, Outcome, Thread};

#[path = "support/lang.rs"]
mod lang;
use lang::*;

/// A random well-typed function `main(a: int, b: int) -> int`.
fn expr() -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        Just(E::A),
        Just(E::B),
        (0u8..3).prop_map(E::Var),
        any::<i16>().prop_map(E::Lit)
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

fn stmt() -> impl Strategy<Value = S> {
    prop_oneof![
        (0u8..3, expr()).prop_map(|(v, e)| S::Set(v, e)),
        (expr(), expr(), 0u8..3, expr()).prop_map(|(a, b, v, e)| S::If(a, b, v, e)),
        (0u8..3, 0u8..12, expr()).prop_map(|(v, n, e)| S::Loop(v, n, e)),
        (0u8..3, expr()).prop_map(|(v, e)| S::Float(v, e)),
    ]
}

/// What a run computed: the value or the fault, and the instructions used.
#[derive(Debug, PartialEq)]
enum Result_ {
    Value(Option<Value>),
    Fault(FaultKind, u32, u32),
}

fn run(program: &rpl_vm::Verified, args: &[Value], slice: u64) -> (Result_, u64) {
    let mut vm = Instance::new(program.clone(), Linker::new(), Limits::default()).expect("links");
    let f = program.module().func("main").expect("main");
    let mut t = Thread::new(program, f, args).expect("thread");
    let mut used = 0u64;
    loop {
        let mut fuel = slice;
        let out = vm.run(&mut t, &mut fuel);
        used += slice - fuel;
        match out {
            Outcome::OutOfFuel => continue,
            Outcome::Finished(v) => return (Result_::Value(v), used),
            Outcome::Faulted(f) => return (Result_::Fault(f.kind, f.func, f.pc), used),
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
        Result_::Fault(FaultKind::Overflow, ..) => RefResult::Fault("overflow"),
        Result_::Fault(FaultKind::DivisionByZero, ..) => RefResult::Fault("division by zero"),
        Result_::Fault(FaultKind::Conversion(_), ..) => RefResult::Fault("conversion"),
        other => panic!("unexpected VM result {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// The compiled program and the reference evaluator agree on every
    /// value and every fault.
    #[test]
    fn compiled_code_agrees_with_the_reference_evaluator(body in prop::collection::vec(stmt(), 0..8), ret in expr(), a in any::<i64>(), b in prop_oneof![any::<i64>(), -3i64..3]) {
        let src = program(&body, &ret);
        let module = rpl_compiler::compile(&src, "diff.rpl").unwrap_or_else(|d| panic!("{src}\n{d:?}")).module;
        let p = verify(module).expect("verifies");
        let got = vm_result(&run(&p, &[Value::Int(a), Value::Int(b)], u64::MAX).0);
        let want = Reference { a, b, v: [1, a, b] }.run(&body, &ret);
        prop_assert_eq!(got, want, "{}", src);
    }
}
