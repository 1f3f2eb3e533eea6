//! The interpreter on hand-built modules, where a listing cannot say it:
//! the loop head's own dispatch against the main one for every simple
//! instruction, and two hostile-input findings. One case per instruction
//! is in `asm/*.rplasm` (run by `asm.rs`, which checks that every opcode
//! has one).

use rpl_bytecode::instr::*;
use rpl_bytecode::module::FuncKind;
use rpl_bytecode::{Type, Value};
use rpl_vm::{verify, Instance, Limits, Linker, Outcome, Thread};

use crate::common;
use common::{module, r};

fn int(x: i64) -> Value {
    Value::Int(x)
}

/// Runs fn0 of `code` on `args` with 1000 fuel: the outcome (a fault as
/// its kind only, since the two placements differ in pc) and the fuel
/// left.
fn run(params: &[Type], ret: Type, args: &[Value], code: Vec<Instr>) -> (String, u64) {
    let m = module(FuncKind::Plain { bounded: false }, params, ret, code);
    let v = verify(m).unwrap_or_else(|e| panic!("verify: {e}"));
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = Instance::new(v, l, Limits::default()).expect("links");
    let mut thread = Thread::new(vm.program(), 0, args).expect("thread");
    let mut fuel = 1000;
    let o = match vm.run(&mut thread, &mut fuel) {
        Outcome::Faulted(f) => format!("fault {}", f.kind),
        o => format!("{o:?}"),
    };
    (o, fuel)
}

fn type_of(k: RegKind) -> Type {
    match k {
        RegKind::Int => Type::Int,
        RegKind::Float => Type::Float,
        RegKind::Str => Type::String,
        RegKind::Counter => unreachable!("no simple row reads a counter"),
    }
}

fn samples(k: RegKind) -> Vec<Value> {
    match k {
        RegKind::Int => [0, 1, -1, 7, i64::MAX, i64::MIN].map(int).to_vec(),
        RegKind::Float => [0.0, -0.0, 1.5, -2.5, f64::NAN, f64::INFINITY]
            .map(Value::Float)
            .to_vec(),
        RegKind::Str => ["", "a", "ab"].map(Value::from).to_vec(),
        RegKind::Counter => vec![],
    }
}

/// The loop head runs some instructions from a dispatch of its own (for
/// the branch predictor). Those arms are written once now, but they had
/// drifted (`MulF` stored its result two ways); this compares, for every
/// row of the table with a fixed signature that reads one or two
/// registers and writes one, the instruction run straight and run as a
/// loop head, on edge values: the same result or fault, at the same cost.
#[test]
fn an_instruction_at_a_loop_head_does_what_it_does_anywhere() {
    let mut checked = 0;
    for op in OPS {
        let SigInfo::Fixed { reads, writes } = op.sig else {
            continue;
        };
        if reads.is_empty() || reads.len() > 2 || writes.len() != 1 || op.term || op.block {
            continue;
        }
        if reads
            .iter()
            .chain(writes)
            .any(|(_, k)| *k == RegKind::Counter)
        {
            continue;
        }
        if op
            .operands
            .iter()
            .any(|(_, k)| matches!(k, OperandKind::Jump | OperandKind::ShortJump))
        {
            continue;
        }
        // Operands: the read registers are r0 (and r1), the written one r2;
        // other operands (immediates) take 3.
        let mut word = op.code as u32;
        let mut shift = 8;
        for (name, kind) in op.operands {
            let bits = match kind {
                OperandKind::Reg | OperandKind::Imm8 | OperandKind::Count => 8,
                _ => 16,
            };
            let value = match (reads.iter().position(|(n, _)| n == name), *kind) {
                (Some(i), _) => i as u32,
                (None, OperandKind::Reg) => 2,
                (None, _) => 3,
            };
            word |= value << shift;
            shift += bits;
        }
        let ins = Instr::decode(word).expect("decodes");
        let params: Vec<Type> = reads.iter().map(|(_, k)| type_of(*k)).collect();
        let ret = type_of(writes[0].1);
        let straight = vec![ins, Instr::Ret { src: r(2) }];
        // The instruction at pc 2 is reached only through the backward
        // jump at pc 4, so it runs from the loop head's dispatch.
        let looped = vec![
            Instr::LoadI {
                dst: r(3),
                imm: Imm16(0),
            },
            Instr::Jmp { off: Jump(2) },
            ins,
            Instr::Ret { src: r(2) },
            Instr::Jmp { off: Jump(-3) },
        ];
        let first = samples(reads[0].1);
        let second = reads.get(1).map_or(vec![int(0)], |(_, k)| samples(*k));
        for a in &first {
            for b in &second {
                let args: Vec<Value> = [a.clone(), b.clone()][..reads.len()].to_vec();
                let (o1, f1) = run(&params, ret, &args, straight.clone());
                let (o2, f2) = run(&params, ret, &args, looped.clone());
                assert_eq!(o1, o2, "{} on {args:?}", op.name);
                // Three more instructions on the way to the head (pc 0, 1
                // and 4); the instruction costs one either way, fault or not.
                assert_eq!(f1, f2 + 3, "{} on {args:?}: fuel", op.name);
            }
        }
        checked += 1;
    }
    assert!(checked >= 30, "only {checked} rows checked");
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
        parallel: 1,
        overflow: Default::default(),
    });
    let v = verify(m).unwrap_or_else(|e| panic!("verify: {e}"));
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = rpl_vm::Vm::new(v, l, rpl_vm::Config::default()).expect("links");
    let lines = crate::common::tick_lines(
        &mut vm,
        &rpl_vm::TickInputs {
            events: vec![(rpl_vm::EventId(go), vec![])],
            ..rpl_vm::TickInputs::default()
        },
    );
    crate::common::assert_fault_line(&lines, "join refused");
    assert_eq!(vm.state(rpl_vm::BehId(0)), rpl_vm::State::Inactive);
}
