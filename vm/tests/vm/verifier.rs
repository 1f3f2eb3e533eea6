//! The verifier where a listing cannot say it: modules too large to
//! write out, every operand at its table's edge, the cost of the type
//! check, and proptests that random and mutated bytes never make the
//! loader or verifier panic. One case per rule is in `asm/verify.rplasm`.

use proptest::prelude::*;
use rpl_bytecode::instr::*;
use rpl_bytecode::module::*;
use rpl_bytecode::{Type, TypeDef};
use rpl_vm::{verify, Instance, Limits, Linker, Outcome, Rule, Thread};

use crate::common;
use common::{module, r};

fn plain(code: Vec<Instr>) -> Module {
    module(
        FuncKind::Plain { bounded: false },
        &[Type::Int],
        Type::Int,
        code,
    )
}

fn ok_code() -> Vec<Instr> {
    vec![
        Instr::AddImm {
            dst: r(1),
            a: r(0),
            imm: Imm8(1),
        },
        Instr::Ret { src: r(1) },
    ]
}

fn rule_of(m: Module) -> Rule {
    match verify(m) {
        Err(e) => {
            assert!(!e.to_string().is_empty());
            e.rule
        }
        Ok(_) => panic!("a broken module verified"),
    }
}

fn with_rule(handlers: Vec<HandlerDef>) -> Module {
    let mut m = module(
        FuncKind::Handler,
        &[Type::Int],
        Type::Bool,
        vec![Instr::Ret { src: r(0) }],
    );
    m.rules.push(RuleDef {
        level: 0,
        preempts: vec![],
        handlers,
        parallel: 1,
        overflow: Default::default(),
    });
    m
}

// One case per rule on a hand-broken module is in `asm/verify.rplasm`
// (run by `asm.rs`); what a listing cannot say stays here.

#[test]
fn too_large() {
    let mut code = vec![
        Instr::LoadI {
            dst: r(1),
            imm: Imm16(0)
        };
        70_000
    ];
    code.push(Instr::Ret { src: r(1) });
    let mut m = plain(code);
    m.funcs[0].regs = 256;
    assert_eq!(rule_of(m), Rule::TooLarge);
}

fn valid_bytes() -> Vec<Vec<u8>> {
    let mut out = vec![rpl_bytecode::encode(&plain(ok_code()))];
    for src in [
        include_str!("../../../examples/elder_assistant.rpl"),
        include_str!("../../../tests/programs/ok/control_flow.rpl"),
        include_str!("../../../tests/programs/ok/expressions.rpl"),
    ] {
        let m = rpl_compiler::compile(src, "x").expect("compiles").module;
        out.push(rpl_bytecode::encode(&m));
    }
    out
}

/// How far a byte string got.
#[derive(Debug, Default)]
struct Reach {
    cases: u32,
    /// Past the header checks, into the decoder proper.
    payload: u32,
    decoded: u32,
    verified: u32,
    ran: u32,
}

/// Loads `bytes`; if they verify, runs every function with zero arguments
/// under a small fuel budget. Must never panic.
fn load_and_run(bytes: &[u8], reach: &mut Reach) {
    reach.cases += 1;
    let m = match rpl_bytecode::decode(bytes) {
        Ok(m) => m,
        Err(e) => {
            reach.payload += (e.offset >= 16) as u32;
            return;
        }
    };
    reach.payload += 1;
    reach.decoded += 1;
    let Ok(v) = verify(m) else { return };
    reach.verified += 1;
    let mut l = Linker::new();
    l.allow_missing = true;
    let Ok(mut vm) = Instance::new(v, l, Limits::default()) else {
        return;
    };
    let mut ran = false;
    for f in 0..vm.program().module().funcs.len() {
        let args: Vec<rpl_bytecode::Value> = vm.program().module().funcs[f]
            .params
            .iter()
            .map(|&t| rpl_bytecode::Value::zero(t))
            .collect();
        if let Ok(mut t) = Thread::new(vm.program(), f as u32, &args) {
            let mut fuel = 5_000;
            while fuel > 0 {
                let before = fuel;
                let out = vm.run(&mut t, &mut fuel);
                ran |= fuel < before;
                match out {
                    Outcome::Wait(_) | Outcome::WaitTick | Outcome::WaitSensor(_) => continue,
                    Outcome::Async { .. } => t.complete_async(rpl_bytecode::Value::Int(0)),
                    _ => break,
                }
            }
        }
    }
    reach.ran += ran as u32;
}

/// A valid header (magic, version, flags, length and checksum) on `payload`.
fn with_header(payload: &[u8]) -> Vec<u8> {
    let mut b = magic_bytes();
    b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    b.extend_from_slice(&rpl_bytecode_crc(payload).to_le_bytes());
    b.extend_from_slice(payload);
    b
}

/// The magic and this build's format version, with the flags word.
fn magic_bytes() -> Vec<u8> {
    let mut b = b"RPLC".to_vec();
    b.extend_from_slice(&rpl_bytecode::encode::VERSION.to_le_bytes());
    b.extend_from_slice(&[0, 0]);
    b
}

fn runner(cases: u32) -> proptest::test_runner::TestRunner {
    proptest::test_runner::TestRunner::new(proptest::test_runner::Config {
        cases,
        failure_persistence: None,
        ..proptest::test_runner::Config::default()
    })
}

/// Random bytes, bare, after the magic, and under a valid header. Bare
/// and magic-only ones stop at the header (the test only shows they do
/// not panic); under a valid header they all reach the decoder proper.
#[test]
fn random_bytes_never_panic() {
    let (bare, magic, headed) = (
        std::cell::RefCell::new(Reach::default()),
        std::cell::RefCell::new(Reach::default()),
        std::cell::RefCell::new(Reach::default()),
    );
    runner(2000)
        .run(&prop::collection::vec(any::<u8>(), 0..600), |bytes| {
            load_and_run(&bytes, &mut bare.borrow_mut());
            let mut with_magic = magic_bytes();
            with_magic.extend_from_slice(&bytes);
            load_and_run(&with_magic, &mut magic.borrow_mut());
            load_and_run(&with_header(&bytes), &mut headed.borrow_mut());
            Ok(())
        })
        .expect("no panic");
    let headed = headed.into_inner();
    println!(
        "bare {:?}\nmagic {:?}\nheaded {headed:?}",
        bare.borrow(),
        magic.borrow()
    );
    assert_eq!(headed.payload, headed.cases, "{headed:?}");
}

/// Valid modules with a few bytes changed, half of them with the checksum
/// repaired so the change reaches the decoder. `tests/mutated.rs` mutates
/// the structure instead and gets far more cases past the verifier.
#[test]
fn mutated_modules_never_panic() {
    let valid = valid_bytes();
    let reach = std::cell::RefCell::new(Reach::default());
    let strategy = (
        0usize..valid.len(),
        prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
        any::<bool>(),
    );
    runner(2000)
        .run(&strategy, |(pick, flips, fix_crc)| {
            let mut bytes = valid[pick].clone();
            for (at, x) in flips {
                let i = 16 + at % (bytes.len() - 16).max(1);
                if i < bytes.len() {
                    bytes[i] ^= x | 1;
                }
            }
            if fix_crc && bytes.len() >= 16 {
                let sum = rpl_bytecode_crc(&bytes[16..]);
                bytes[12..16].copy_from_slice(&sum.to_le_bytes());
            }
            load_and_run(&bytes, &mut reach.borrow_mut());
            Ok(())
        })
        .expect("no panic");
    let r = reach.into_inner();
    println!("{r:?}");
    // About half have a repaired checksum and reach the decoder proper.
    assert!(r.payload * 3 >= r.cases, "{r:?}");
    assert!(r.decoded > 0 && r.verified > 0, "{r:?}");
}

/// CRC-32 as the format computes it (duplicated here on purpose: the test
/// must not trust the code under test to forge checksums).
fn rpl_bytecode_crc(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Bytes after the last table are refused, even under a repaired header:
/// a module file holds one module and nothing else.
#[test]
fn trailing_bytes_are_refused() {
    for bytes in valid_bytes() {
        assert!(rpl_bytecode::decode(&bytes).is_ok());
        for extra in [&[0u8][..], &[1, 2, 3], &[0; 64]] {
            let mut b = bytes.clone();
            b.extend_from_slice(extra);
            let len = (b.len() - 16) as u32;
            b[8..12].copy_from_slice(&len.to_le_bytes());
            let sum = rpl_bytecode_crc(&b[16..]);
            b[12..16].copy_from_slice(&sum.to_le_bytes());
            let e = rpl_bytecode::decode(&b).expect_err("trailing bytes");
            assert_eq!(
                e.kind,
                rpl_bytecode::DecodeErrorKind::TrailingBytes { count: extra.len() },
                "{e}"
            );
            assert_eq!(e.offset, bytes.len(), "{e}");
        }
    }
}

#[test]
fn truncated_modules_are_rejected_with_an_offset() {
    for bytes in valid_bytes() {
        for n in [0, 3, 15, 16, bytes.len() / 2, bytes.len() - 1] {
            let e = rpl_bytecode::decode(&bytes[..n]).expect_err("truncated");
            assert!(e.to_string().starts_with("offset "), "{e}");
        }
    }
}

// ------------------------------------------------- found by cargo-mutants

/// Errors say which rule, where (function and pc, or function) and what.
#[test]
fn errors_name_their_rule_and_place() {
    let e = verify(plain(vec![
        Instr::Jmp { off: Jump(1) },
        Instr::Ret { src: r(0) },
    ]))
    .expect_err("jump");
    assert_eq!(
        e.to_string(),
        "jump target outside the function (function 0, pc 0): to 2"
    );
    let mut m = plain(ok_code());
    m.funcs[0].regs = 0;
    let e = verify(m).expect_err("frame");
    assert_eq!(
        e.to_string(),
        "frame size or argument window out of range (function 0): 0 registers for 1 parameters"
    );
    let mut m = plain(ok_code());
    m.funcs[0].code.pop();
    let e = verify(m).expect_err("falls off");
    assert_eq!(
        e.to_string(),
        "code is empty or runs off its end (function 0)"
    );
    let mut m = plain(ok_code());
    m.globals[0].init = Const::Float(1.0);
    let e = verify(m).expect_err("global");
    assert_eq!(
        e.to_string(),
        "global initial value does not fit its type: global `g`"
    );
    let rules = [
        Rule::FaultEvent,
        Rule::Index,
        Rule::Register,
        Rule::Jump,
        Rule::FallsOffEnd,
        Rule::FrameSize,
        Rule::Placement,
        Rule::OperandType,
        Rule::Signature,
        Rule::HandlerTree,
        Rule::Bound,
        Rule::Timer,
        Rule::GlobalInit,
        Rule::DuplicateName,
        Rule::UnknownNative,
        Rule::TooLarge,
        Rule::DebugInfo,
    ];
    let texts: std::collections::BTreeSet<&str> = rules.iter().map(|r| r.describe()).collect();
    assert_eq!(texts.len(), rules.len(), "each rule has its own text");
}

/// Every index operand is checked against its table's length exactly:
/// the length itself is out of range.
#[test]
fn every_index_operand_stops_at_its_table_length() {
    let m0 = plain(ok_code());
    let one = |ins: Instr| plain(vec![ins, Instr::Ret { src: r(0) }]);
    let cases = [
        (
            "register",
            one(Instr::Move {
                dst: r(8),
                src: r(0),
            }),
            Rule::Register,
        ),
        (
            "constant",
            one(Instr::LoadK {
                dst: r(1),
                k: ConstIdx(m0.consts.len() as u16),
            }),
            Rule::Index,
        ),
        (
            "function",
            one(Instr::Call {
                f: FuncIdx(m0.funcs.len() as u16),
                base: r(1),
            }),
            Rule::Index,
        ),
        (
            "native",
            one(Instr::CallNative {
                n: NativeIdx(m0.natives.len() as u16),
                base: r(1),
            }),
            Rule::Index,
        ),
        (
            "extern",
            one(Instr::CallExtern {
                x: ExternIdx(m0.externs.len() as u16),
                base: r(1),
            }),
            Rule::Index,
        ),
        (
            "event",
            one(Instr::Emit {
                e: EventIdx(m0.events.len() as u16),
                base: r(1),
            }),
            Rule::Index,
        ),
        (
            "behaviour",
            one(Instr::Quit {
                b: BehaviourIdx(m0.behaviours.len() as u16),
            }),
            Rule::Index,
        ),
        (
            "global",
            one(Instr::GetGlobal {
                dst: r(1),
                g: GlobalIdx(m0.globals.len() as u16),
            }),
            Rule::Index,
        ),
        (
            "sensor",
            one(Instr::GetSensor {
                dst: r(1),
                s: SensorIdx(m0.sensors.len() as u16),
            }),
            Rule::Index,
        ),
        (
            "site",
            one(Instr::Edge {
                r: r(0),
                site: SiteIdx(m0.sites as u16),
            }),
            Rule::Index,
        ),
    ];
    for (what, m, rule) in cases {
        assert_eq!(rule_of(m), rule, "{what} index equal to the table length");
    }
}

/// Argument windows of calls, emits and fires must fit the frame: two
/// arguments from R[6] fit 8 registers, from R[7] they do not.
#[test]
fn argument_windows_fit_the_frame() {
    let two = |kind: FuncKind, ins: fn(u8) -> Instr, base: u8| {
        let mut m = module(
            kind,
            &[],
            Type::Unit,
            vec![
                Instr::LoadI {
                    dst: r(6),
                    imm: Imm16(1),
                },
                Instr::LoadI {
                    dst: r(7),
                    imm: Imm16(2),
                },
                ins(base),
                Instr::RetNone {},
            ],
        );
        // Everything callable takes two ints.
        m.funcs[1].params.push(Type::Int);
        m.funcs[1].regs = 2;
        m.natives[0] = NativeImport {
            name: "min".into(),
            params: vec![Type::Int, Type::Int],
            ret: Type::Int,
            variadic: false,
        };
        for x in &mut m.externs {
            x.params.push(Type::Int);
        }
        m.events[1].outputs.push(("w".into(), Type::Int));
        if let Ok(bounds) = rpl_bytecode::bound::compute_all(&m) {
            for (f, b) in m.funcs.iter_mut().zip(bounds) {
                f.bound = b;
            }
        }
        m
    };
    type Case = (&'static str, FuncKind, fn(u8) -> Instr);
    let cases: [Case; 6] = [
        ("Call", FuncKind::Plain { bounded: false }, |b| {
            Instr::Call {
                f: FuncIdx(1),
                base: r(b),
            }
        }),
        ("CallNative", FuncKind::Plain { bounded: false }, |b| {
            Instr::CallNative {
                n: NativeIdx(0),
                base: r(b),
            }
        }),
        ("CallExtern", FuncKind::Plain { bounded: false }, |b| {
            Instr::CallExtern {
                x: ExternIdx(0),
                base: r(b),
            }
        }),
        ("CallAsync", FuncKind::Behaviour, |b| Instr::CallAsync {
            x: ExternIdx(1),
            base: r(b),
        }),
        ("Emit", FuncKind::Handler, |b| Instr::Emit {
            e: EventIdx(1),
            base: r(b),
        }),
        ("Fire", FuncKind::Detector, |b| Instr::Fire {
            e: EventIdx(1),
            base: r(b),
        }),
    ];
    for (what, kind, ins) in cases {
        let ret = if kind == FuncKind::Handler {
            Type::Bool
        } else {
            Type::Unit
        };
        let mut ok = two(kind, ins, 6);
        let mut bad = two(kind, ins, 7);
        if ret == Type::Bool {
            for m in [&mut ok, &mut bad] {
                m.funcs[0].ret = Type::Bool;
                let n = m.funcs[0].code.len();
                m.funcs[0].code[n - 1] = Instr::Ret { src: r(6) };
            }
        }
        if let Err(e) = verify(ok) {
            panic!("{what} from R[6]: {e}");
        }
        assert_eq!(rule_of(bad), Rule::FrameSize, "{what} from R[7]");
    }
}

/// `fire` only in the detector of its own event; a variadic native only
/// through `Log`.
#[test]
fn fire_belongs_to_its_own_detector_and_log_to_its_instruction() {
    let mut m = module(
        FuncKind::Detector,
        &[],
        Type::Unit,
        vec![
            Instr::LoadI {
                dst: r(0),
                imm: Imm16(1),
            },
            Instr::Fire {
                e: EventIdx(2),
                base: r(0),
            },
            Instr::RetNone {},
        ],
    );
    m.events.push(EventDef {
        name: "Other".into(),
        outputs: vec![("v".into(), Type::Int)],
        source: EventSource::None,
    });
    assert_eq!(rule_of(m), Rule::Placement, "fire of another event");
    let mut m = plain(vec![
        Instr::CallNative {
            n: NativeIdx(1),
            base: r(0),
        },
        Instr::Ret { src: r(0) },
    ]);
    m.natives.push(NativeImport {
        name: "log".into(),
        params: vec![],
        ret: Type::Unit,
        variadic: true,
    });
    assert_eq!(rule_of(m), Rule::Placement, "log through CallNative");
}

/// A register written with different kinds on two paths holds neither,
/// whichever path the verifier walks first.
#[test]
fn a_merge_of_two_kinds_is_no_kind() {
    let int = Instr::LoadI {
        dst: r(1),
        imm: Imm16(1),
    };
    let float = Instr::LoadK {
        dst: r(1),
        k: ConstIdx(1),
    };
    for (fall, jump) in [(int, float), (float, int)] {
        let m = plain(vec![
            Instr::JmpIf {
                cond: r(0),
                off: Jump(2),
            },
            fall,
            Instr::Jmp { off: Jump(1) },
            jump,
            Instr::AddImm {
                dst: r(2),
                a: r(1),
                imm: Imm8(1),
            },
            Instr::Ret { src: r(2) },
        ]);
        assert_eq!(rule_of(m), Rule::OperandType, "{fall:?} / {jump:?}");
    }
}

/// Table rules: event outputs (at most 255, never unit), detectors (a
/// detector function without parameters, inputs in range), handlers
/// (return a bool, bind at most the event's values), frames (at least the
/// parameters, at most 256 registers).
#[test]
fn table_rules_on_events_detectors_handlers_and_frames() {
    let mut m = plain(ok_code());
    m.events[1].outputs = vec![("v".into(), Type::Int); 255];
    assert!(verify(m).is_ok(), "255 outputs");
    let mut m = plain(ok_code());
    m.events[1].outputs = vec![("v".into(), Type::Int); 256];
    assert_eq!(rule_of(m), Rule::Signature, "256 outputs");
    let mut m = plain(ok_code());
    m.events[1].outputs.push(("u".into(), Type::Unit));
    assert_eq!(rule_of(m), Rule::Signature, "a unit output");

    let detector = || module(FuncKind::Detector, &[], Type::Unit, vec![Instr::RetNone {}]);
    assert!(verify(detector()).is_ok());
    let mut m = detector();
    m.events[1].source = EventSource::Detector {
        func: 1,
        inputs: vec![0],
    };
    assert_eq!(rule_of(m), Rule::Signature, "a plain function as detector");
    let m = module(
        FuncKind::Detector,
        &[Type::Int],
        Type::Unit,
        vec![Instr::RetNone {}],
    );
    assert_eq!(rule_of(m), Rule::Signature, "a detector with a parameter");
    let mut m = detector();
    m.events[1].source = EventSource::Detector {
        func: 0,
        inputs: vec![1],
    };
    assert_eq!(rule_of(m), Rule::Index, "an input past the sensors");

    let h = HandlerDef {
        event: 1,
        parent: None,
        func: 0,
    };
    let mut m = with_rule(vec![h.clone()]);
    m.funcs[0].ret = Type::Int;
    assert_eq!(rule_of(m), Rule::Signature, "a handler returning int");
    let mut m = with_rule(vec![h]);
    m.funcs[0].params = vec![Type::Int, Type::Int];
    m.funcs[0].regs = 2;
    assert_eq!(rule_of(m), Rule::Signature, "binds two values of E(int)");

    let mut m = plain(ok_code());
    m.funcs[1].params.push(Type::Int);
    m.funcs[1].regs = 1;
    assert_eq!(
        rule_of(m),
        Rule::FrameSize,
        "fewer registers than parameters"
    );
    let mut m = plain(ok_code());
    m.funcs[0].regs = 257;
    assert_eq!(rule_of(m), Rule::FrameSize, "257 registers");
}

/// The verifier's work limit is a bound: exactly at it is accepted.
#[test]
fn the_work_limit_is_inclusive() {
    let cells = rpl_vm::verify::MAX_VERIFY_CELLS;
    let mut code = vec![Instr::LoadI {
        dst: r(1),
        imm: Imm16(0),
    }];
    let n = cells / 256;
    code.resize(n - 1, code[0]);
    code.push(Instr::Ret { src: r(1) });
    let mut m = plain(code);
    m.funcs[0].regs = 256;
    assert_eq!(m.funcs[0].code.len() * 256, cells);
    assert!(verify(m.clone()).is_ok());
    let first = m.funcs[0].code[0];
    m.funcs[0].code.insert(0, first);
    assert_eq!(rule_of(m), Rule::TooLarge);
}

/// Hostile-input finding 6: 255 diamonds, each making one register `Bad`
/// on one branch, ahead of a 64,000-instruction tail. The type check used
/// to walk paths depth first with a state per instruction, so it re-walked
/// the tail once per diamond and copied the whole register file at every
/// step: 4.6 s for this one function in a release build, 37 s for a
/// crafted 2.6 MB module of such functions.
fn diamonds_then_a_tail(tail: usize) -> Module {
    let mut code = Vec::new();
    for i in 0..=255u8 {
        code.push(Instr::LoadI {
            dst: r(i),
            imm: Imm16(0),
        });
    }
    for i in 1..=255u8 {
        code.push(Instr::JmpIf {
            cond: r(0),
            off: Jump(1),
        });
        code.push(Instr::LoadK {
            dst: r(i),
            k: ConstIdx(1),
        });
    }
    for _ in 0..tail {
        code.push(Instr::AddImm {
            dst: r(0),
            a: r(0),
            imm: Imm8(1),
        });
    }
    code.push(Instr::Ret { src: r(0) });
    let mut m = plain(code);
    m.funcs[0].regs = 256;
    m
}

#[test]
fn the_type_check_walks_straight_code_and_diamonds_once() {
    let m = diamonds_then_a_tail(64_000);
    let n: u64 = m.funcs.iter().map(|f| f.code.len() as u64).sum();
    let (result, steps) = rpl_vm::verify::verify_counting(m);
    assert!(result.is_ok(), "{:?}", result.err());
    assert_eq!(steps, n, "{steps} steps for {n} instructions");
    // And the merges still see what each diamond did: reading a register
    // that one branch made a float is refused.
    let mut m = diamonds_then_a_tail(10);
    let last = m.funcs[0].code.len() - 1;
    m.funcs[0].code.insert(
        last,
        Instr::AddImm {
            dst: r(0),
            a: r(7),
            imm: Imm8(1),
        },
    );
    assert_eq!(rule_of(m), Rule::OperandType);
}

/// Loops are walked again only while their entry changes; compiled
/// programs stay within a small multiple of their size.
#[test]
fn the_type_check_of_compiled_programs_is_near_linear() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut checked = 0;
    for dir in ["examples", "tests/programs", "spec/conformance"] {
        let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.extension().is_none_or(|x| x != "rpl") {
                continue;
            }
            let src = std::fs::read_to_string(&p).expect("readable");
            let Ok(c) = rpl_compiler::compile(&src, "x.rpl") else {
                continue;
            };
            let n: u64 = c.module.funcs.iter().map(|f| f.code.len() as u64).sum();
            let (r, steps) = rpl_vm::verify::verify_counting(c.module);
            assert!(r.is_ok(), "{}", p.display());
            assert!(
                steps <= 3 * n,
                "{}: {steps} steps for {n} instructions",
                p.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} programs found");
}

/// The type table, where a listing cannot name the broken entry: a list
/// of a later type, a record of no fields, a type index past the table,
/// a constant that does not fit its type. (The code-level kind checks of
/// records, lists and counters are cases in `asm/verify.rplasm`.)
#[test]
fn the_type_table_is_checked() {
    let mut m = plain(ok_code());
    m.types.push(TypeDef::List {
        elem: Type::Record(4),
        cap: 2,
    });
    assert_eq!(rule_of(m), Rule::Signature);
    let mut m = plain(ok_code());
    m.types.push(TypeDef::Record {
        name: "E".into(),
        fields: vec![],
    });
    assert_eq!(rule_of(m), Rule::Signature);
    let mut m = plain(ok_code());
    m.globals[0].ty = Type::Record(7);
    assert_eq!(rule_of(m), Rule::Index);
    let mut m = plain(ok_code());
    m.consts.push(Const::Agg(1, vec![Const::Int(1); 4]));
    assert_eq!(rule_of(m), Rule::Signature, "four items in a [int; 3]");
}
