//! A hand-built module for the instruction and verifier tests.
#![allow(dead_code)]

use rpl_bytecode::instr::*;
use rpl_bytecode::module::*;
use rpl_bytecode::{Type, TypeDef};

pub fn r(x: u8) -> Reg {
    Reg(x)
}

/// A module whose function 0 is `code`, with helpers around it: function 1
/// is `inc(int) -> int`, function 2 the body of `$B(int)`, event 1 `E(int)`
/// (detected by function 0 when it is a detector), extern 0 `ext(int) ->
/// int`, extern 1 `async aext(int) -> int`, native 0 `abs(int)`, global 0
/// `g: int = 7`, sensor 0 `s: float`, constants 2^40, 2.5 and "ab".
pub fn module(kind: FuncKind, params: &[Type], ret: Type, code: Vec<Instr>) -> Module {
    let f = |name: &str, kind, params: &[Type], ret, regs, code| Func {
        name: name.into(),
        kind,
        params: params.to_vec(),
        ret,
        regs,
        bound: 0,
        code,
        lines: vec![(0, 1)],
        locals: vec![],
    };
    let mut m = Module {
        source_name: "hand.rpl".into(),
        files: vec![],
        // t0 = Pose { x: float, y: float }, t1 = [int; 3], t2 = Mode { A, B }.
        types: vec![
            TypeDef::Record {
                name: "Pose".into(),
                fields: vec![("x".into(), Type::Float), ("y".into(), Type::Float)],
            },
            TypeDef::List {
                elem: Type::Int,
                cap: 3,
            },
            TypeDef::Enum {
                name: "Mode".into(),
                variants: vec!["A".into(), "B".into()],
            },
        ],
        consts: vec![
            Const::Int(1 << 40),
            Const::Float(2.5),
            Const::Str("ab".into()),
            Const::Agg(0, vec![Const::Float(1.0), Const::Float(2.0)]),
        ],
        funcs: vec![
            f("test", kind, params, ret, 8, code),
            f(
                "inc",
                FuncKind::Plain { bounded: true },
                &[Type::Int],
                Type::Int,
                1,
                vec![
                    Instr::AddImm {
                        dst: r(0),
                        a: r(0),
                        imm: Imm8(1),
                    },
                    Instr::Ret { src: r(0) },
                ],
            ),
            f(
                "$B",
                FuncKind::Behaviour,
                &[Type::Int],
                Type::Unit,
                1,
                vec![Instr::RetNone {}],
            ),
        ],
        natives: vec![NativeImport {
            name: "abs".into(),
            params: vec![Type::Int],
            ret: Type::Int,
            variadic: false,
        }],
        externs: vec![
            ExternDef {
                name: "ext".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                is_async: false,
            },
            ExternDef {
                name: "aext".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                is_async: true,
            },
        ],
        sensors: vec![SensorDef {
            name: "s".into(),
            ty: Type::Float,
        }],
        resources: vec![],
        globals: vec![GlobalDef {
            name: "g".into(),
            ty: Type::Int,
            init: Const::Int(7),
        }],
        events: vec![
            EventDef {
                name: "Fault".into(),
                outputs: vec![
                    ("behaviour".into(), Type::String),
                    ("message".into(), Type::String),
                ],
                source: EventSource::None,
            },
            EventDef {
                name: "E".into(),
                outputs: vec![("v".into(), Type::Int)],
                source: if kind == FuncKind::Detector {
                    EventSource::Detector {
                        func: 0,
                        inputs: vec![0],
                    }
                } else {
                    EventSource::None
                },
            },
        ],
        behaviours: vec![BehaviourDef {
            name: "B".into(),
            params: vec![("n".into(), Type::Int)],
            uses: vec![],
            body: 2,
            hooks: Hooks::default(),
            instances: 0,
        }],
        rules: vec![],
        sites: 1,
    };
    // Broken code has no bound; the verifier reports it.
    if let Ok(bounds) = rpl_bytecode::bound::compute_all(&m) {
        for (f, b) in m.funcs.iter_mut().zip(bounds) {
            f.bound = b;
        }
    }
    m
}

/// `src` compiled, verified and linked with no host functions.
pub fn vm_of(src: &str, config: rpl_vm::Config) -> rpl_vm::Vm {
    let module = rpl_compiler::compile(src, "test.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    let program = rpl_vm::verify(module).expect("verifies");
    rpl_vm::Vm::new(program, rpl_vm::Linker::new(), config).expect("links")
}

/// Runs one tick on `inputs`; its trace records as JSON lines.
pub fn tick_lines(vm: &mut rpl_vm::Vm, inputs: &rpl_vm::TickInputs) -> Vec<String> {
    let m = vm.module().clone();
    let r = vm.tick(inputs).expect("tick");
    r.records.iter().map(|x| x.to_json(&m)).collect()
}

/// Asserts that one of `lines` is a fault whose message contains `why`.
pub fn assert_fault_line(lines: &[String], why: &str) {
    assert!(
        lines
            .iter()
            .any(|l| l.contains(r#""kind":"fault""#) && l.contains(why)),
        "no fault with {why:?} in {lines:#?}"
    );
}
