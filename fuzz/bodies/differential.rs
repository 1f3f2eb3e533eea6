//! Differential testing for long runs: structured input builds a program
//! of the generated language (`vm/tests/support/lang.rs`); the compiled
//! code and the reference evaluator must agree on every value and every
//! fault (the whole message: kind, function, line), both as written and
//! with its arguments folded in as constants.

#[path = "../../vm/tests/support/lang.rs"]
mod lang;

use arbitrary::{Result, Unstructured};
use lang::{program_with, Args, Cmp, RefResult, Reference, C, E, S};
use rpl_bytecode::Value;
use rpl_vm::{CallError, FaultKind, Instance, Limits, Linker};

const OPS: [&str; 5] = ["+", "-", "*", "/", "%"];

fn expr(u: &mut Unstructured, depth: u32) -> Result<E> {
    let leaf = depth == 0 || u.ratio(1, 3)?;
    if leaf {
        return Ok(match u.int_in_range(0..=3)? {
            0 => E::A,
            1 => E::B,
            2 => E::Var(u.int_in_range(0..=2)?),
            // Mostly 16 bits, sometimes past them (a pool constant).
            _ if u.ratio(1, 4)? => E::Lit(u.arbitrary()?),
            _ => E::Lit(u.arbitrary::<i16>()?.into()),
        });
    }
    Ok(if u.ratio(1, 5)? {
        E::Call(Box::new(expr(u, depth - 1)?))
    } else {
        E::Bin(
            OPS[u.choose_index(OPS.len())?],
            Box::new(expr(u, depth - 1)?),
            Box::new(expr(u, depth - 1)?),
        )
    })
}

fn cond(u: &mut Unstructured, depth: u32) -> Result<C> {
    if depth == 0 || u.ratio(1, 3)? {
        return Ok(if u.ratio(1, 8)? {
            C::Const(u.arbitrary()?)
        } else {
            C::Cmp(
                expr(u, 2)?,
                Cmp::ALL[u.choose_index(Cmp::ALL.len())?],
                u.int_in_range(-4..=4)?,
            )
        });
    }
    Ok(match u.int_in_range(0..=2)? {
        0 => C::And(Box::new(cond(u, depth - 1)?), Box::new(cond(u, depth - 1)?)),
        1 => C::Or(Box::new(cond(u, depth - 1)?), Box::new(cond(u, depth - 1)?)),
        _ => C::Not(Box::new(cond(u, depth - 1)?)),
    })
}

fn stmt(u: &mut Unstructured) -> Result<S> {
    Ok(match u.int_in_range(0..=14)? {
        0 => S::Set(u.int_in_range(0..=2)?, expr(u, 3)?),
        1 => S::If(
            expr(u, 2)?,
            expr(u, 2)?,
            u.int_in_range(0..=2)?,
            expr(u, 3)?,
        ),
        2 => S::Loop(u.int_in_range(0..=2)?, u.int_in_range(0..=11)?, expr(u, 3)?),
        3 => S::Float(u.int_in_range(0..=2)?, u.int_in_range(0..=2)?, expr(u, 3)?),
        4 => S::Rec(u.int_in_range(0..=2)?, expr(u, 2)?, expr(u, 2)?),
        5 => S::List(
            u.int_in_range(0..=2)?,
            expr(u, 2)?,
            expr(u, 2)?,
            expr(u, 2)?,
        ),
        6 => S::Match(u.int_in_range(0..=2)?, expr(u, 3)?),
        7 => S::IfK(
            expr(u, 2)?,
            match u.int_in_range(0..=5)? {
                0 => i8::MIN,
                1 => i8::MAX,
                _ => u.int_in_range(-5..=5)?,
            },
            Cmp::ALL[u.choose_index(Cmp::ALL.len())?],
            u.int_in_range(0..=2)?,
            expr(u, 3)?,
        ),
        8 => S::LoopIf(u.int_in_range(0..=2)?, u.int_in_range(0..=7)?, expr(u, 3)?),
        9 => S::FloatAcc(
            u.int_in_range(0..=2)?,
            u.int_in_range(0..=2)?,
            u.int_in_range(0..=5)?,
            expr(u, 3)?,
        ),
        10 => {
            let mut k = [0i8; 4];
            for slot in &mut k {
                // Mostly close together, so that tables form and values
                // repeat (the first arm keeps a value).
                *slot = match u.int_in_range(0..=7)? {
                    0 => i8::MIN,
                    1 => i8::MAX,
                    2 => u.int_in_range(-8..=8)?,
                    _ => u.int_in_range(-3..=4)?,
                };
            }
            S::Chain(u.int_in_range(0..=2)?, k, u.arbitrary()?, expr(u, 3)?)
        }
        11 => S::IfC(cond(u, 3)?, u.int_in_range(0..=2)?, expr(u, 3)?),
        12 => S::WhileC(u.int_in_range(0..=2)?, cond(u, 3)?),
        13 => S::Nest(
            u.int_in_range(0..=2)?,
            expr(u, 3)?,
            [
                u.int_in_range(-2..=3)?,
                u.int_in_range(-2..=3)?,
                u.int_in_range(-2..=3)?,
            ],
            u.arbitrary()?,
        ),
        _ => S::FloatLoop(
            u.int_in_range(0..=2)?,
            u.int_in_range(0..=2)?,
            u.int_in_range(0..=5)?,
            expr(u, 3)?,
        ),
    })
}

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let Ok(n) = u.int_in_range(0..=7usize) else {
        return;
    };
    let Ok(body) = (0..n).map(|_| stmt(&mut u)).collect::<Result<Vec<S>>>() else {
        return;
    };
    let Ok(ret) = expr(&mut u, 4) else { return };
    let (Ok(a), Ok(b)) = (u.arbitrary::<i64>(), u.arbitrary::<i64>()) else {
        return;
    };
    let want = Reference { a, b, v: [1, a, b] }.run(&body, &ret);
    for args in [Args::Params, Args::Consts(a, b)] {
        let src = program_with(&body, &ret, args);
        let module = rpl_compiler::compile(&src, "diff.rpl")
            .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
            .module;
        let p = rpl_vm::verify(module).expect("compiled code verifies");
        let mut vm = Instance::new(p, Linker::new(), Limits::default()).expect("links");
        let got = match vm.call("main", &[Value::Int(a), Value::Int(b)]) {
            Ok(Some(Value::Int(x))) => RefResult::Value(x),
            Err(CallError::Fault(f)) => match f.kind {
                FaultKind::Overflow
                | FaultKind::DivisionByZero
                | FaultKind::Conversion(_)
                | FaultKind::IndexOutOfRange { .. } => RefResult::Fault(f.to_string()),
                other => panic!("unexpected fault {other:?}\n{src}"),
            },
            other => panic!("unexpected result {other:?}\n{src}"),
        };
        assert_eq!(got, want, "{src}\na = {a}, b = {b}");
    }
}
