//! Properties over generated programs: the serialized module runs exactly
//! as the in-memory one, and preempting a thread every N instructions
//! changes nothing it computes.

use proptest::prelude::*;
use rpl_bytecode::Value;
use rpl_vm::{verify, FaultKind, Instance, Limits, Linker, Outcome, Thread};

/// A random well-typed function `main(a: int, b: int) -> int`.
#[derive(Debug, Clone)]
enum E {
    A,
    B,
    Var(u8),
    Lit(i16),
    Bin(&'static str, Box<E>, Box<E>),
    Call(Box<E>),
}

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

fn show(e: &E) -> String {
    match e {
        E::A => "a".into(),
        E::B => "b".into(),
        E::Var(i) => format!("v{i}"),
        E::Lit(n) => format!("({n})"),
        E::Bin(op, a, b) => format!("({} {op} {})", show(a), show(b)),
        E::Call(a) => format!("helper({})", show(a)),
    }
}

#[derive(Debug, Clone)]
enum S {
    Set(u8, E),
    If(E, E, u8, E),
    Loop(u8, u8, E),
    Float(u8, E),
}

fn stmt() -> impl Strategy<Value = S> {
    prop_oneof![
        (0u8..3, expr()).prop_map(|(v, e)| S::Set(v, e)),
        (expr(), expr(), 0u8..3, expr()).prop_map(|(a, b, v, e)| S::If(a, b, v, e)),
        (0u8..3, 0u8..12, expr()).prop_map(|(v, n, e)| S::Loop(v, n, e)),
        (0u8..3, expr()).prop_map(|(v, e)| S::Float(v, e)),
    ]
}

fn program(body: &[S], ret: &E) -> String {
    let mut s = String::from(
        "fn helper(x: int) -> int { if x > 1000 { return x / 7; } return x * 3 - 1; }\n\
         fn main(a: int, b: int) -> int {\n  let v0 = 1;\n  let v1 = a;\n  let v2 = b;\n",
    );
    for st in body {
        match st {
            S::Set(v, e) => s += &format!("  v{v} = {};\n", show(e)),
            S::If(a, b, v, e) => {
                s += &format!(
                    "  if {} < {} {{ v{v} = {}; }} else {{ v{v} += 1; }}\n",
                    show(a),
                    show(b),
                    show(e)
                )
            }
            S::Loop(v, n, e) => {
                s += &format!(
                    "  for i in 0..{n} {{ v{v} = {} + i; if v{v} > 100000 {{ break; }} }}\n",
                    show(e)
                )
            }
            S::Float(v, e) => {
                s += &format!(
                    "  let f{v} = float({}) * 0.5 + 0.25; v{v} = int(floor(f{v}));\n",
                    show(e)
                )
            }
        }
    }
    s += &format!("  return {};\n}}\n", show(ret));
    s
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

/// What the reference evaluator says a program does.
#[derive(Debug, PartialEq)]
enum RefResult {
    Value(i64),
    Fault(&'static str),
}

type Ev<T> = Result<T, &'static str>;

/// A reference evaluator for the generated language, written from
/// `spec/semantics.md` (checked 64-bit integers, left-to-right evaluation,
/// `i64::MIN % -1 == 0`), independent of the compiler and the VM.
struct Reference {
    a: i64,
    b: i64,
    v: [i64; 3],
}

impl Reference {
    fn helper(x: i64) -> Ev<i64> {
        if x > 1000 {
            Ok(x / 7)
        } else {
            x.checked_mul(3)
                .and_then(|y| y.checked_sub(1))
                .ok_or("overflow")
        }
    }

    fn eval(&self, e: &E) -> Ev<i64> {
        Ok(match e {
            E::A => self.a,
            E::B => self.b,
            E::Var(i) => self.v[*i as usize],
            E::Lit(n) => *n as i64,
            E::Call(x) => Self::helper(self.eval(x)?)?,
            E::Bin(op, x, y) => {
                let (l, r) = (self.eval(x)?, self.eval(y)?);
                match *op {
                    "+" => l.checked_add(r).ok_or("overflow")?,
                    "-" => l.checked_sub(r).ok_or("overflow")?,
                    "*" => l.checked_mul(r).ok_or("overflow")?,
                    "/" if r == 0 => return Err("division by zero"),
                    "/" => l.checked_div(r).ok_or("overflow")?,
                    "%" if r == 0 => return Err("division by zero"),
                    _ => l.wrapping_rem(r),
                }
            }
        })
    }

    fn run(&mut self, body: &[S], ret: &E) -> RefResult {
        let r: Ev<i64> = (|| {
            for st in body {
                match st {
                    S::Set(v, e) => self.v[*v as usize] = self.eval(e)?,
                    S::If(a, b, v, e) => {
                        if self.eval(a)? < self.eval(b)? {
                            self.v[*v as usize] = self.eval(e)?;
                        } else {
                            self.v[*v as usize] =
                                self.v[*v as usize].checked_add(1).ok_or("overflow")?;
                        }
                    }
                    S::Loop(v, n, e) => {
                        for i in 0..*n as i64 {
                            self.v[*v as usize] = self.eval(e)?.checked_add(i).ok_or("overflow")?;
                            if self.v[*v as usize] > 100_000 {
                                break;
                            }
                        }
                    }
                    S::Float(v, e) => {
                        let f = self.eval(e)? as f64 * 0.5 + 0.25;
                        let fl = f.floor();
                        if fl.is_nan()
                            || !(-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0)
                                .contains(&fl)
                        {
                            return Err("conversion");
                        }
                        self.v[*v as usize] = fl as i64;
                    }
                }
            }
            self.eval(ret)
        })();
        match r {
            Ok(x) => RefResult::Value(x),
            Err(f) => RefResult::Fault(f),
        }
    }
}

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
