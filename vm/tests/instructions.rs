//! One test per instruction, on hand-built modules. A last test checks that
//! every opcode of the table is covered here.

use rpl_bytecode::instr::*;
use rpl_bytecode::module::FuncKind;
use rpl_bytecode::{Type, Value};
use rpl_vm::{verify, FaultKind, Instance, Limits, Linker, Op, Outcome, Thread};
use std::collections::BTreeSet;

mod common;
use common::{module, r};

struct Run {
    outcome: Outcome,
    vm: Instance,
    thread: Thread,
}

fn run_kind(kind: FuncKind, params: &[Type], ret: Type, args: &[Value], code: Vec<Instr>) -> Run {
    let m = module(kind, params, ret, code);
    let v = verify(m).unwrap_or_else(|e| panic!("verify: {e}"));
    let mut l = Linker::new();
    l.func("ext", &[Type::Int], Type::Int, |a| match a {
        [Value::Int(x)] if *x >= 0 => Ok(Value::Int(x * 10)),
        _ => Err("negative".into()),
    });
    l.async_func("aext", &[Type::Int], Type::Int);
    let mut vm = Instance::new(v, l, Limits::default()).expect("links");
    vm.set_sensor(0, Value::Float(0.75))
        .expect("a float sensor");
    let mut thread = Thread::new(vm.program(), 0, args).expect("thread");
    let mut fuel = 1000;
    let outcome = vm.run(&mut thread, &mut fuel);
    Run {
        outcome,
        vm,
        thread,
    }
}

/// Runs a plain function `(int, int) -> ret` on `a`, `b`.
fn run2(ret: Type, a: Value, b: Value, ta: Type, code: Vec<Instr>) -> Outcome {
    run_kind(
        FuncKind::Plain { bounded: false },
        &[ta, ta],
        ret,
        &[a, b],
        code,
    )
    .outcome
}

fn ret(v: Value) -> Outcome {
    Outcome::Finished(Some(v))
}

fn int(x: i64) -> Value {
    Value::Int(x)
}

fn fl(x: f64) -> Value {
    Value::Float(x)
}

fn faulted(o: &Outcome) -> FaultKind {
    match o {
        Outcome::Faulted(f) => f.kind.clone(),
        other => panic!("expected a fault, got {other:?}"),
    }
}

/// `dst := a OP b; return dst` on two ints.
fn binop_i(make: fn(Reg, Reg, Reg) -> Instr, a: i64, b: i64) -> Outcome {
    run2(
        Type::Int,
        int(a),
        int(b),
        Type::Int,
        vec![make(r(2), r(0), r(1)), Instr::Ret { src: r(2) }],
    )
}

fn binop_f(make: fn(Reg, Reg, Reg) -> Instr, a: f64, b: f64, out: Type) -> Outcome {
    run2(
        out,
        fl(a),
        fl(b),
        Type::Float,
        vec![make(r(2), r(0), r(1)), Instr::Ret { src: r(2) }],
    )
}

fn binop_s(make: fn(Reg, Reg, Reg) -> Instr, a: &str, b: &str, out: Type) -> Outcome {
    run2(
        out,
        Value::from(a),
        Value::from(b),
        Type::String,
        vec![make(r(2), r(0), r(1)), Instr::Ret { src: r(2) }],
    )
}

macro_rules! bin {
    ($v:ident) => {
        |dst, a, b| Instr::$v { dst, a, b }
    };
}

#[test]
fn moves_and_loads() {
    let plain = FuncKind::Plain { bounded: false };
    let o = run_kind(
        plain,
        &[Type::Int],
        Type::Int,
        &[int(5)],
        vec![
            Instr::Move {
                dst: r(1),
                src: r(0),
            },
            Instr::Ret { src: r(1) },
        ],
    );
    assert_eq!(o.outcome, ret(int(5)));
    let o = run_kind(
        plain,
        &[],
        Type::Int,
        &[],
        vec![
            Instr::LoadK {
                dst: r(0),
                k: ConstIdx(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(int(1 << 40)));
    let o = run_kind(
        plain,
        &[],
        Type::String,
        &[],
        vec![
            Instr::LoadK {
                dst: r(0),
                k: ConstIdx(2),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(Value::from("ab")));
    let o = run_kind(
        plain,
        &[],
        Type::Int,
        &[],
        vec![
            Instr::LoadI {
                dst: r(0),
                imm: Imm16(-300),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(int(-300)));
    let o = run_kind(
        plain,
        &[],
        Type::Int,
        &[],
        vec![
            Instr::GetGlobal {
                dst: r(0),
                g: GlobalIdx(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(int(7)));
    let o = run_kind(
        plain,
        &[Type::Int],
        Type::Unit,
        &[int(9)],
        vec![
            Instr::SetGlobal {
                src: r(0),
                g: GlobalIdx(0),
            },
            Instr::RetNone {},
        ],
    );
    assert_eq!(o.vm.globals()[0], int(9));
    let o = run_kind(
        plain,
        &[],
        Type::Float,
        &[],
        vec![
            Instr::GetSensor {
                dst: r(0),
                s: SensorIdx(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(fl(0.75)));
}

#[test]
fn integer_arithmetic() {
    assert_eq!(binop_i(bin!(AddI), 2, 3), ret(int(5)));
    assert_eq!(
        faulted(&binop_i(bin!(AddI), i64::MAX, 1)),
        FaultKind::Overflow
    );
    assert_eq!(binop_i(bin!(SubI), 2, 3), ret(int(-1)));
    assert_eq!(
        faulted(&binop_i(bin!(SubI), i64::MIN, 1)),
        FaultKind::Overflow
    );
    assert_eq!(binop_i(bin!(MulI), -4, 3), ret(int(-12)));
    assert_eq!(
        faulted(&binop_i(bin!(MulI), i64::MAX, 2)),
        FaultKind::Overflow
    );
    assert_eq!(binop_i(bin!(DivI), -7, 2), ret(int(-3)));
    assert_eq!(
        faulted(&binop_i(bin!(DivI), 1, 0)),
        FaultKind::DivisionByZero
    );
    assert_eq!(
        faulted(&binop_i(bin!(DivI), i64::MIN, -1)),
        FaultKind::Overflow
    );
    assert_eq!(binop_i(bin!(RemI), -7, 2), ret(int(-1)));
    assert_eq!(binop_i(bin!(RemI), i64::MIN, -1), ret(int(0)));
    assert_eq!(
        faulted(&binop_i(bin!(RemI), 1, 0)),
        FaultKind::DivisionByZero
    );
    let neg = |x| {
        run2(
            Type::Int,
            int(x),
            int(0),
            Type::Int,
            vec![Instr::NegI { dst: r(2), a: r(0) }, Instr::Ret { src: r(2) }],
        )
    };
    assert_eq!(neg(5), ret(int(-5)));
    assert_eq!(faulted(&neg(i64::MIN)), FaultKind::Overflow);
    let addimm = |x| {
        run2(
            Type::Int,
            int(x),
            int(0),
            Type::Int,
            vec![
                Instr::AddImm {
                    dst: r(2),
                    a: r(0),
                    imm: Imm8(-128),
                },
                Instr::Ret { src: r(2) },
            ],
        )
    };
    assert_eq!(addimm(100), ret(int(-28)));
    assert_eq!(faulted(&addimm(i64::MIN)), FaultKind::Overflow);
}

#[test]
fn float_arithmetic() {
    let f = Type::Float;
    assert_eq!(binop_f(bin!(AddF), 0.1, 0.2, f), ret(fl(0.1 + 0.2)));
    assert_eq!(binop_f(bin!(SubF), 1.0, 0.25, f), ret(fl(0.75)));
    assert_eq!(binop_f(bin!(MulF), 1.5, -2.0, f), ret(fl(-3.0)));
    assert_eq!(
        binop_f(bin!(DivF), 1.0, 0.0, f),
        ret(fl(f64::INFINITY)),
        "IEEE, no fault"
    );
    assert_eq!(binop_f(bin!(RemF), 7.5, 2.0, f), ret(fl(1.5)));
    let neg = run2(
        f,
        fl(2.0),
        fl(0.0),
        f,
        vec![Instr::NegF { dst: r(2), a: r(0) }, Instr::Ret { src: r(2) }],
    );
    assert_eq!(neg, ret(fl(-2.0)));
}

#[test]
fn durations_with_floats() {
    let run = |make: fn(Reg, Reg, Reg) -> Instr, d: i64, x: f64| {
        run_kind(
            FuncKind::Plain { bounded: false },
            &[Type::Duration, Type::Float],
            Type::Duration,
            &[int(d), fl(x)],
            vec![make(r(2), r(0), r(1)), Instr::Ret { src: r(2) }],
        )
        .outcome
    };
    assert_eq!(run(bin!(MulDF), 1_000_000, 1.5), ret(int(1_500_000)));
    assert_eq!(
        run(bin!(MulDF), 3, 0.5),
        ret(int(2)),
        "1.5 µs rounds away from zero"
    );
    assert_eq!(faulted(&run(bin!(MulDF), 1, f64::NAN)), FaultKind::Overflow);
    assert_eq!(run(bin!(DivDF), 1_000_000, 4.0), ret(int(250_000)));
    assert_eq!(faulted(&run(bin!(DivDF), 1, 0.0)), FaultKind::Overflow);
    let dd = run2(
        Type::Float,
        int(3),
        int(2),
        Type::Duration,
        vec![
            Instr::DivDD {
                dst: r(2),
                a: r(0),
                b: r(1),
            },
            Instr::Ret { src: r(2) },
        ],
    );
    assert_eq!(dd, ret(fl(1.5)));
}

#[test]
fn strings_and_comparisons() {
    assert_eq!(
        binop_s(bin!(Concat), "ro", "bot", Type::String),
        ret(Value::from("robot"))
    );
    let b = Type::Bool;
    assert_eq!(binop_i(bin!(EqI), 2, 2), ret(int(1)));
    assert_eq!(binop_i(bin!(NeI), 2, 2), ret(int(0)));
    assert_eq!(binop_i(bin!(LtI), 1, 2), ret(int(1)));
    assert_eq!(binop_i(bin!(LeI), 2, 2), ret(int(1)));
    assert_eq!(binop_f(bin!(EqF), f64::NAN, f64::NAN, b), ret(int(0)));
    assert_eq!(binop_f(bin!(NeF), f64::NAN, f64::NAN, b), ret(int(1)));
    assert_eq!(binop_f(bin!(LtF), -0.0, 0.0, b), ret(int(0)));
    assert_eq!(binop_f(bin!(LeF), -0.0, 0.0, b), ret(int(1)));
    assert_eq!(binop_s(bin!(EqS), "a", "a", b), ret(int(1)));
    assert_eq!(binop_s(bin!(NeS), "a", "b", b), ret(int(1)));
    assert_eq!(binop_s(bin!(LtS), "B", "a", b), ret(int(1)), "bytewise");
    assert_eq!(binop_s(bin!(LeS), "b", "a", b), ret(int(0)));
    let not = run2(
        b,
        int(0),
        int(0),
        b,
        vec![Instr::Not { dst: r(2), a: r(0) }, Instr::Ret { src: r(2) }],
    );
    assert_eq!(not, ret(int(1)));
}

#[test]
fn control_flow() {
    // return a < b ? 10 : 20, through each kind of jump.
    let pick = |jump: Instr, a: i64, b: i64| {
        run2(
            Type::Int,
            int(a),
            int(b),
            Type::Int,
            vec![
                Instr::LtI {
                    dst: r(2),
                    a: r(0),
                    b: r(1),
                },
                jump,
                Instr::LoadI {
                    dst: r(3),
                    imm: Imm16(20),
                },
                Instr::Ret { src: r(3) },
                Instr::LoadI {
                    dst: r(3),
                    imm: Imm16(10),
                },
                Instr::Ret { src: r(3) },
            ],
        )
    };
    assert_eq!(
        pick(
            Instr::JmpIf {
                cond: r(2),
                off: Jump(2)
            },
            1,
            2
        ),
        ret(int(10))
    );
    assert_eq!(
        pick(
            Instr::JmpIf {
                cond: r(2),
                off: Jump(2)
            },
            2,
            1
        ),
        ret(int(20))
    );
    assert_eq!(
        pick(
            Instr::JmpIfNot {
                cond: r(2),
                off: Jump(2)
            },
            1,
            2
        ),
        ret(int(20))
    );
    assert_eq!(
        pick(
            Instr::JmpLtI {
                a: r(0),
                b: r(1),
                off: ShortJump(2)
            },
            1,
            2
        ),
        ret(int(10))
    );
    assert_eq!(
        pick(
            Instr::JmpLtI {
                a: r(0),
                b: r(1),
                off: ShortJump(2)
            },
            3,
            2
        ),
        ret(int(20))
    );
    assert_eq!(pick(Instr::Jmp { off: Jump(2) }, 9, 9), ret(int(10)));
    // ForLoop: count r0 up to r1, adding one to r2 each time round.
    let count = |from: i64, to: i64| {
        run2(
            Type::Int,
            int(from),
            int(to),
            Type::Int,
            vec![
                Instr::LoadI {
                    dst: r(2),
                    imm: Imm16(0),
                },
                Instr::AddImm {
                    dst: r(2),
                    a: r(2),
                    imm: Imm8(1),
                },
                Instr::ForLoop {
                    i: r(0),
                    n: r(1),
                    off: ShortJump(-2),
                },
                Instr::Ret { src: r(2) },
            ],
        )
    };
    assert_eq!(count(0, 5), ret(int(5)));
    assert_eq!(
        count(7, 3),
        ret(int(1)),
        "the body runs once, then the test fails"
    );
    assert_eq!(faulted(&count(i64::MAX, i64::MAX)), FaultKind::Overflow);
    let none = run_kind(
        FuncKind::Plain { bounded: false },
        &[],
        Type::Unit,
        &[],
        vec![Instr::RetNone {}],
    );
    assert_eq!(none.outcome, Outcome::Finished(None));
    let missing = run_kind(
        FuncKind::Plain { bounded: false },
        &[],
        Type::Int,
        &[],
        vec![Instr::RetNone {}],
    );
    assert_eq!(faulted(&missing.outcome), FaultKind::MissingReturn);
}

#[test]
fn calls() {
    let plain = FuncKind::Plain { bounded: false };
    let o = run_kind(
        plain,
        &[Type::Int],
        Type::Int,
        &[int(4)],
        vec![
            Instr::Call {
                f: FuncIdx(1),
                base: r(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(int(5)));
    let o = run_kind(
        plain,
        &[Type::Int],
        Type::Int,
        &[int(-4)],
        vec![
            Instr::CallNative {
                n: NativeIdx(0),
                base: r(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.outcome, ret(int(4)));
    let ext = |x| {
        run_kind(
            plain,
            &[Type::Int],
            Type::Int,
            &[int(x)],
            vec![
                Instr::CallExtern {
                    x: ExternIdx(0),
                    base: r(0),
                },
                Instr::Ret { src: r(0) },
            ],
        )
    };
    assert_eq!(ext(4).outcome, ret(int(40)));
    assert!(
        matches!(faulted(&ext(-1).outcome), FaultKind::Extern { message, .. } if message == "negative")
    );
    let beh = FuncKind::Behaviour;
    let mut o = run_kind(
        beh,
        &[Type::Int],
        Type::Unit,
        &[int(3)],
        vec![
            Instr::CallAsync {
                x: ExternIdx(1),
                base: r(0),
            },
            Instr::SetGlobal {
                src: r(0),
                g: GlobalIdx(0),
            },
            Instr::RetNone {},
        ],
    );
    assert_eq!(
        o.outcome,
        Outcome::Async {
            ext: 1,
            args: vec![int(3)],
            within_us: None,
        }
    );
    assert!(o.thread.awaiting_async());
    o.thread.complete_async(int(99));
    let mut fuel = 10;
    assert_eq!(o.vm.run(&mut o.thread, &mut fuel), Outcome::Finished(None));
    assert_eq!(o.vm.globals()[0], int(99));
    let o = run_kind(
        plain,
        &[Type::String, Type::String],
        Type::Unit,
        &[Value::from("a"), Value::from("b")],
        vec![
            Instr::Log {
                base: r(0),
                count: Count(2),
            },
            Instr::RetNone {},
        ],
    );
    assert_eq!(o.vm.logs(), vec!["a b".to_owned()]);
}

#[test]
fn time() {
    let beh = FuncKind::Behaviour;
    let mut o = run_kind(
        beh,
        &[Type::Duration],
        Type::Unit,
        &[int(500_000)],
        vec![
            Instr::Wait { d: r(0) },
            Instr::WaitTick {},
            Instr::RetNone {},
        ],
    );
    assert_eq!(o.outcome, Outcome::Wait(500_000));
    let mut fuel = 10;
    assert_eq!(o.vm.run(&mut o.thread, &mut fuel), Outcome::WaitTick);
    assert_eq!(o.vm.run(&mut o.thread, &mut fuel), Outcome::Finished(None));
    assert_eq!(fuel, 8, "WaitTick and RetNone ran on this fuel");
}

#[test]
fn events_and_behaviours() {
    let h = FuncKind::Handler;
    let o = run_kind(
        h,
        &[],
        Type::Bool,
        &[],
        vec![
            Instr::LoadI {
                dst: r(0),
                imm: Imm16(2),
            },
            Instr::Emit {
                e: EventIdx(1),
                base: r(0),
            },
            Instr::Join {
                b: BehaviourIdx(0),
                base: r(0),
            },
            Instr::Suspend { b: BehaviourIdx(0) },
            Instr::Resume { b: BehaviourIdx(0) },
            Instr::Quit { b: BehaviourIdx(0) },
            Instr::Restart {
                b: BehaviourIdx(0),
                base: r(0),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    assert_eq!(o.vm.effects().emitted, vec![(1, vec![int(2)])]);
    assert_eq!(
        o.vm.effects().ops,
        vec![
            Op::Join(0, vec![int(2)]),
            Op::Suspend(0),
            Op::Resume(0),
            Op::Quit(0),
            Op::Restart(0, vec![int(2)])
        ]
    );
    let d = FuncKind::Detector;
    // Edge: the first call sees false -> true and fires once.
    let code = vec![
        Instr::LoadI {
            dst: r(0),
            imm: Imm16(1),
        },
        Instr::Edge {
            r: r(0),
            site: SiteIdx(0),
        },
        Instr::JmpIfNot {
            cond: r(0),
            off: Jump(3),
        },
        Instr::LoadI {
            dst: r(1),
            imm: Imm16(5),
        },
        Instr::Fire {
            e: EventIdx(1),
            base: r(1),
        },
        Instr::Fire {
            e: EventIdx(1),
            base: r(0),
        },
        Instr::RetNone {},
    ];
    let mut o = run_kind(d, &[], Type::Unit, &[], code);
    assert_eq!(
        o.vm.effects().fired,
        Some((1, vec![int(5)])),
        "the second fire is ignored"
    );
    assert_eq!(o.vm.sites(), vec![true]);
    o.vm.clear_effects();
    let mut t = Thread::new(o.vm.program(), 0, &[]).expect("thread");
    let mut fuel = 100;
    o.vm.run(&mut t, &mut fuel);
    assert_eq!(o.vm.effects().fired, None, "still true: no new edge");
}

#[test]
fn async_calls_with_a_deadline() {
    // r0 = the argument, r1 = the deadline; afterwards r0 holds the result
    // and r1 whether it came in time: `r0 * 10 + r1` goes to global 0.
    let code = || {
        vec![
            Instr::CallAsyncWithin {
                x: ExternIdx(1),
                base: r(0),
            },
            Instr::LoadI {
                dst: r(2),
                imm: Imm16(10),
            },
            Instr::MulI {
                dst: r(3),
                a: r(0),
                b: r(2),
            },
            Instr::AddI {
                dst: r(3),
                a: r(3),
                b: r(1),
            },
            Instr::SetGlobal {
                src: r(3),
                g: GlobalIdx(0),
            },
            Instr::RetNone {},
        ]
    };
    let mut o = run_kind(
        FuncKind::Behaviour,
        &[Type::Int, Type::Duration],
        Type::Unit,
        &[int(3), int(250_000)],
        code(),
    );
    assert_eq!(
        o.outcome,
        Outcome::Async {
            ext: 1,
            args: vec![int(3)],
            within_us: Some(250_000),
        }
    );
    o.thread.complete_async(int(7));
    let mut fuel = 10;
    assert_eq!(o.vm.run(&mut o.thread, &mut fuel), Outcome::Finished(None));
    assert_eq!(o.vm.globals()[0], int(71), "in time: the result, and 1");
    let mut o = run_kind(
        FuncKind::Behaviour,
        &[Type::Int, Type::Duration],
        Type::Unit,
        &[int(3), int(250_000)],
        code(),
    );
    o.thread.time_out_async(int(0));
    let mut fuel = 10;
    assert_eq!(o.vm.run(&mut o.thread, &mut fuel), Outcome::Finished(None));
    assert_eq!(o.vm.globals()[0], int(0), "too late: the zero, and 0");
}

/// Runs a plain `(float, float) -> ret` function on 1.5 and 2.5.
fn run_ff(ret: Type, code: Vec<Instr>) -> Outcome {
    run2(ret, fl(1.5), fl(2.5), Type::Float, code)
}

/// The test module's types: t0 `Pose { x: float, y: float }`, t1
/// `[int; 3]`, t2 `Mode { A, B }`.
fn pose(x: f64, y: f64) -> Value {
    Value::Agg(rpl_bytecode::Agg::unmetered(vec![fl(x), fl(y)], 2))
}

#[test]
fn records() {
    // r2..r3 = the fields; MakeRecord folds them into r2.
    let make = || {
        vec![
            Instr::Move {
                dst: r(2),
                src: r(0),
            },
            Instr::Move {
                dst: r(3),
                src: r(1),
            },
            Instr::MakeRecord {
                dst: r(2),
                t: TypeIdx(0),
            },
        ]
    };
    let mut code = make();
    code.push(Instr::Ret { src: r(2) });
    assert_eq!(run_ff(Type::Record(0), code), ret(pose(1.5, 2.5)));
    // GetField reads by position.
    let mut code = make();
    code.extend([
        Instr::GetField {
            dst: r(4),
            a: r(2),
            i: Count(1),
        },
        Instr::Ret { src: r(4) },
    ]);
    assert_eq!(run_ff(Type::Float, code), ret(fl(2.5)));
    // A copy is a value: SetField on it leaves the original, and EqA/NeA
    // compare field by field.
    let mut code = make();
    code.extend([
        Instr::Move {
            dst: r(4),
            src: r(2),
        },
        Instr::SetField {
            a: r(4),
            i: Count(0),
            src: r(1),
        },
        Instr::GetField {
            dst: r(5),
            a: r(2),
            i: Count(0),
        },
        Instr::Ret { src: r(5) },
    ]);
    assert_eq!(
        run_ff(Type::Float, code),
        ret(fl(1.5)),
        "the original is unchanged"
    );
    let mut code = make();
    code.extend([
        Instr::Move {
            dst: r(4),
            src: r(2),
        },
        Instr::EqA {
            dst: r(5),
            a: r(2),
            b: r(4),
        },
        Instr::SetField {
            a: r(4),
            i: Count(0),
            src: r(1),
        },
        Instr::NeA {
            dst: r(6),
            a: r(2),
            b: r(4),
        },
        Instr::AddI {
            dst: r(7),
            a: r(5),
            b: r(6),
        },
        Instr::Ret { src: r(7) },
    ]);
    assert_eq!(
        run_ff(Type::Int, code),
        ret(int(2)),
        "equal, then different"
    );
    // A record constant loads like any constant.
    let code = vec![
        Instr::LoadK {
            dst: r(2),
            k: ConstIdx(3),
        },
        Instr::Ret { src: r(2) },
    ];
    assert_eq!(run_ff(Type::Record(0), code), ret(pose(1.0, 2.0)));
    // ToStr writes it as the trace does.
    let mut code = make();
    code.extend([
        Instr::ToStr {
            dst: r(2),
            t: TypeIdx(0),
        },
        Instr::Ret { src: r(2) },
    ]);
    assert_eq!(
        run_ff(Type::String, code),
        ret(Value::from("Pose { x: 1.5, y: 2.5 }"))
    );
    let code = vec![
        Instr::LoadI {
            dst: r(2),
            imm: Imm16(1),
        },
        Instr::ToStr {
            dst: r(2),
            t: TypeIdx(2),
        },
        Instr::Ret { src: r(2) },
    ];
    assert_eq!(run_ff(Type::String, code), ret(Value::from("Mode::B")));
}

#[test]
fn lists() {
    let start = || {
        vec![
            Instr::MakeList {
                dst: r(2),
                t: TypeIdx(1),
            },
            Instr::LoadI {
                dst: r(3),
                imm: Imm16(7),
            },
            Instr::Push { a: r(2), src: r(3) },
            Instr::LoadI {
                dst: r(3),
                imm: Imm16(8),
            },
            Instr::Push { a: r(2), src: r(3) },
        ]
    };
    let list = |xs: &[i64]| {
        Value::Agg(rpl_bytecode::Agg::unmetered(
            xs.iter().map(|&x| int(x)).collect(),
            3,
        ))
    };
    let mut code = start();
    code.push(Instr::Ret { src: r(2) });
    assert_eq!(run_ff(Type::List(1), code), ret(list(&[7, 8])));
    // Len, Index, SetIndex, Pop.
    let mut code = start();
    code.extend([
        Instr::Len { dst: r(4), a: r(2) },
        Instr::LoadI {
            dst: r(5),
            imm: Imm16(1),
        },
        Instr::Index {
            dst: r(6),
            a: r(2),
            i: r(5),
        },
        Instr::MulI {
            dst: r(7),
            a: r(4),
            b: r(6),
        },
        Instr::Ret { src: r(7) },
    ]);
    assert_eq!(run_ff(Type::Int, code), ret(int(16)), "len 2 × xs[1] 8");
    let mut code = start();
    code.extend([
        Instr::LoadI {
            dst: r(5),
            imm: Imm16(0),
        },
        Instr::LoadI {
            dst: r(6),
            imm: Imm16(9),
        },
        Instr::Move {
            dst: r(7),
            src: r(2),
        },
        Instr::SetIndex {
            a: r(2),
            i: r(5),
            src: r(6),
        },
        Instr::Pop { dst: r(4), a: r(7) },
        Instr::Push { a: r(7), src: r(4) },
        Instr::Push { a: r(7), src: r(4) },
        Instr::EqA {
            dst: r(4),
            a: r(2),
            b: r(7),
        },
        Instr::Ret { src: r(2) },
    ]);
    assert_eq!(
        run_ff(Type::List(1), code),
        ret(list(&[9, 8])),
        "the copy was not written"
    );
    // Out of range, full and empty are faults.
    let mut code = start();
    code.extend([
        Instr::LoadI {
            dst: r(5),
            imm: Imm16(2),
        },
        Instr::Index {
            dst: r(6),
            a: r(2),
            i: r(5),
        },
        Instr::Ret { src: r(6) },
    ]);
    assert_eq!(
        faulted(&run_ff(Type::Int, code)),
        FaultKind::IndexOutOfRange { index: 2, len: 2 }
    );
    let mut code = start();
    code.extend([
        Instr::LoadI {
            dst: r(5),
            imm: Imm16(-1),
        },
        Instr::SetIndex {
            a: r(2),
            i: r(5),
            src: r(3),
        },
        Instr::Ret { src: r(3) },
    ]);
    assert_eq!(
        faulted(&run_ff(Type::Int, code)),
        FaultKind::IndexOutOfRange { index: -1, len: 2 }
    );
    let mut code = start();
    code.extend([
        Instr::Push { a: r(2), src: r(3) },
        Instr::Push { a: r(2), src: r(3) },
        Instr::Ret { src: r(3) },
    ]);
    assert_eq!(
        faulted(&run_ff(Type::Int, code)),
        FaultKind::ListFull { cap: 3 }
    );
    let code = vec![
        Instr::MakeList {
            dst: r(2),
            t: TypeIdx(1),
        },
        Instr::Pop { dst: r(3), a: r(2) },
        Instr::Ret { src: r(3) },
    ];
    assert_eq!(faulted(&run_ff(Type::Int, code)), FaultKind::ListEmpty);
}

#[test]
fn bounded_loops() {
    // A loop of five trips: LoopInit sets the counter, LoopBack counts it
    // down and jumps back while it is above zero.
    let code = vec![
        Instr::LoadI {
            dst: r(2),
            imm: Imm16(0),
        },
        Instr::LoopInit {
            c: r(3),
            k: Trips(5),
        },
        Instr::AddImm {
            dst: r(2),
            a: r(2),
            imm: Imm8(1),
        },
        Instr::LoopBack {
            c: r(3),
            off: Jump(-2),
        },
        Instr::Ret { src: r(2) },
    ];
    assert_eq!(run_ff(Type::Int, code), ret(int(5)));
}

/// The bodies of this file's `#[test]` functions, without comments.
fn test_bodies(src: &str) -> Vec<(&str, String)> {
    let mut out = Vec::new();
    let mut rest = src;
    while let Some(at) = rest.find("#[test]\nfn ") {
        let after = &rest[at + "#[test]\nfn ".len()..];
        let name = &after[..after.find('(').unwrap_or(0)];
        let open = after.find('{').expect("a body");
        let mut depth = 0usize;
        let mut end = open;
        for (i, c) in after[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + i;
                        break;
                    }
                }
                _ => {}
            }
        }
        let body: String = after[open..end]
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join("\n");
        out.push((name, body));
        rest = &after[end..];
    }
    out
}

/// Every opcode is built by a test here that asserts something about it
/// (not merely named somewhere in the file, or in a helper or comment).
#[test]
fn every_opcode_is_tested_here() {
    let src = include_str!("instructions.rs");
    let bodies = test_bodies(src);
    assert!(bodies.len() >= 10, "{} test bodies found", bodies.len());
    let tested: BTreeSet<&str> = OPS
        .iter()
        .map(|o| o.name)
        .filter(|n| {
            bodies.iter().any(|(name, b)| {
                *name != "every_opcode_is_tested_here"
                    && b.contains("assert")
                    && (b.contains(&format!("Instr::{n} ")) || b.contains(&format!("bin!({n})")))
            })
        })
        .collect();
    let missing: Vec<&str> = OPS
        .iter()
        .map(|o| o.name)
        .filter(|n| !tested.contains(n))
        .collect();
    assert!(missing.is_empty(), "untested instructions: {missing:?}");
}

/// Hostile-input finding 5: the verifier keeps the base register's kind
/// across a call of a unit async extern, but the completion used to write
/// the host's value into that register (any value is accepted for a unit
/// extern). A unit call's completion now writes nothing, so what the
/// verifier assumed holds.
#[test]
fn a_unit_async_completion_writes_no_register() {
    let mut m = module(
        FuncKind::Behaviour,
        &[Type::Int],
        Type::Unit,
        vec![
            Instr::CallAsync {
                x: ExternIdx(2),
                base: r(0),
            },
            // r0 is still the int argument, as the verifier assumed.
            Instr::AddImm {
                dst: r(1),
                a: r(0),
                imm: Imm8(1),
            },
            Instr::SetGlobal {
                src: r(1),
                g: GlobalIdx(0),
            },
            Instr::RetNone {},
        ],
    );
    m.externs.push(rpl_bytecode::module::ExternDef {
        name: "uext".into(),
        params: vec![],
        ret: Type::Unit,
        is_async: true,
    });
    let v = verify(m).unwrap_or_else(|e| panic!("verify: {e}"));
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = Instance::new(v, l, Limits::default()).expect("links");
    let mut thread = Thread::new(vm.program(), 0, &[int(41)]).expect("thread");
    let mut fuel = 100;
    assert!(matches!(
        vm.run(&mut thread, &mut fuel),
        Outcome::Async { ext: 2, .. }
    ));
    assert!(!thread.awaiting_async(), "a unit call awaits no value");
    thread.complete_async(Value::from("not an int"));
    assert_eq!(vm.run(&mut thread, &mut fuel), Outcome::Finished(None));
    assert_eq!(vm.globals()[0], int(42));
}

/// A join whose arguments do not fit the behaviour (crafted bytecode: an
/// int 5 for a bool parameter, which register kinds cannot tell apart) was
/// traced `applied: true` and then dropped. It is a traced fault now.
#[test]
fn a_join_that_does_not_fit_is_a_fault_not_a_silent_drop() {
    use rpl_bytecode::module::{EventDef, HandlerDef, RuleDef};
    let mut m = module(
        FuncKind::Handler,
        &[],
        Type::Bool,
        vec![
            Instr::LoadI {
                dst: r(0),
                imm: Imm16(5),
            },
            Instr::Join {
                b: BehaviourIdx(0),
                base: r(0),
            },
            Instr::LoadI {
                dst: r(0),
                imm: Imm16(1),
            },
            Instr::Ret { src: r(0) },
        ],
    );
    m.behaviours[0].params[0].1 = Type::Bool;
    m.funcs[2].params[0] = Type::Bool;
    m.events.push(EventDef {
        name: "Go".into(),
        outputs: vec![],
        source: rpl_bytecode::module::EventSource::None,
    });
    let go = (m.events.len() - 1) as u32;
    m.rules.push(RuleDef {
        level: 0,
        preempts: vec![],
        handlers: vec![HandlerDef {
            event: go,
            parent: None,
            func: 0,
        }],
    });
    let v = verify(m).unwrap_or_else(|e| panic!("verify: {e}"));
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = rpl_vm::Vm::new(v, l, rpl_vm::Config::default()).expect("links");
    let module = vm.module().clone();
    let r = vm
        .tick(&rpl_vm::TickInputs {
            events: vec![(go, vec![])],
            ..rpl_vm::TickInputs::default()
        })
        .expect("tick");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains(r#""kind":"fault""#) && l.contains("join refused")),
        "{lines:#?}"
    );
    assert_eq!(vm.state(0), rpl_vm::State::Inactive);
}
