//! Structure-aware loader fuzzing: valid modules (the case study and the
//! corpus) with mutated operands, code and tables, written out with a
//! correct header, then loaded, verified, run on the interpreter and on
//! the scheduler. Nothing may panic, and the test counts how many cases
//! reach each stage and asserts that the mutations get past the loader to
//! the verifier, and past the verifier to the VM, in useful numbers.

use proptest::prelude::*;
use proptest::test_runner::{Config as PtConfig, TestRunner};
use rpl_bytecode::instr::Instr;
use rpl_bytecode::module::{EventSource, FuncKind, Module};
use rpl_bytecode::{Type, Value};
use rpl_vm::{verify, Config, Instance, Limits, Linker, Outcome, Thread, TickInputs, Vm};
use std::cell::RefCell;

fn seeds() -> Vec<Module> {
    [
        include_str!("../../../examples/elder_assistant.rpl"),
        include_str!("../../../tests/programs/ok/control_flow.rpl"),
        include_str!("../../../tests/programs/ok/expressions.rpl"),
        include_str!("../../../spec/conformance/suspension.rpl"),
        include_str!("../../../spec/conformance/faults.rpl"),
        // Jump tables: a flipped bit of `n` or an entry makes a table
        // that ends early, runs past the code or holds another instruction.
        include_str!("../../../spec/conformance/switch.rpl"),
    ]
    .iter()
    .map(|src| {
        rpl_compiler::compile(src, "seed.rpl")
            .expect("compiles")
            .module
    })
    .collect()
}

/// One structured change; the numbers pick what to change and how.
#[derive(Debug, Clone)]
enum Mutation {
    /// Flip one operand bit of an instruction (the opcode byte is kept).
    OperandBit {
        f: usize,
        pc: usize,
        bit: u8,
    },
    /// Add a small delta to the whole operand field.
    OperandNudge {
        f: usize,
        pc: usize,
        delta: i8,
    },
    /// Replace an instruction by another one of the module.
    Replace {
        f: usize,
        pc: usize,
        from: usize,
    },
    Delete {
        f: usize,
        pc: usize,
    },
    Swap {
        f: usize,
        a: usize,
        b: usize,
    },
    /// Change a table entry.
    Table {
        which: u8,
        i: usize,
        x: usize,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let u = any::<usize>();
    prop_oneof![
        4 => (u, u, 8u8..32).prop_map(|(f, pc, bit)| Mutation::OperandBit { f, pc, bit }),
        3 => (u, u, -3i8..4).prop_map(|(f, pc, delta)| Mutation::OperandNudge { f, pc, delta }),
        2 => (u, u, u).prop_map(|(f, pc, from)| Mutation::Replace { f, pc, from }),
        1 => (u, u).prop_map(|(f, pc)| Mutation::Delete { f, pc }),
        1 => (u, u, u).prop_map(|(f, a, b)| Mutation::Swap { f, a, b }),
        3 => (0u8..14, u, u).prop_map(|(which, i, x)| Mutation::Table { which, i, x }),
    ]
}

const TYPES: [Type; 6] = [
    Type::Unit,
    Type::Int,
    Type::Float,
    Type::Bool,
    Type::String,
    Type::Duration,
];

/// The entry `i` picks, modulo the length; none in an empty table.
fn pick<T>(v: &mut [T], i: usize) -> Option<&mut T> {
    let n = v.len();
    if n == 0 {
        None
    } else {
        v.get_mut(i % n)
    }
}

fn apply(m: &mut Module, mu: &Mutation) {
    let nf = m.funcs.len();
    match *mu {
        Mutation::OperandBit { f, pc, bit } => {
            let c = &mut m.funcs[f % nf].code;
            if !c.is_empty() {
                let i = pc % c.len();
                if let Some(x) = Instr::decode(c[i].encode() ^ (1 << bit)) {
                    c[i] = x;
                }
            }
        }
        Mutation::OperandNudge { f, pc, delta } => {
            let c = &mut m.funcs[f % nf].code;
            if !c.is_empty() {
                let i = pc % c.len();
                let w = c[i].encode();
                let ops = (w >> 8).wrapping_add(delta as i32 as u32) & 0xFF_FFFF;
                if let Some(x) = Instr::decode((w & 0xFF) | (ops << 8)) {
                    c[i] = x;
                }
            }
        }
        Mutation::Replace { f, pc, from } => {
            let all: Vec<Instr> = m
                .funcs
                .iter()
                .flat_map(|f| f.code.iter().copied())
                .collect();
            let c = &mut m.funcs[f % nf].code;
            if !c.is_empty() && !all.is_empty() {
                let i = pc % c.len();
                c[i] = all[from % all.len()];
            }
        }
        Mutation::Delete { f, pc } => {
            let c = m.funcs[f % nf].code.len();
            if c > 1 {
                m.funcs[f % nf].code.remove(pc % c);
            }
        }
        Mutation::Swap { f, a, b } => {
            let c = &mut m.funcs[f % nf].code;
            if !c.is_empty() {
                let n = c.len();
                c.swap(a % n, b % n);
            }
        }
        Mutation::Table { which, i, x } => {
            let ty = TYPES[x % TYPES.len()];
            let small = (x % 7) as u32;
            match which {
                0 => {
                    let f = &mut m.funcs[i % nf];
                    f.regs = (f.regs as i64 + (x % 5) as i64 - 2).clamp(0, 300) as u16;
                }
                1 => {
                    let f = &mut m.funcs[i % nf];
                    if x % 2 == 0 {
                        f.params.push(ty);
                    } else {
                        f.params.pop();
                    }
                }
                2 => m.funcs[i % nf].ret = ty,
                3 => {
                    m.funcs[i % nf].kind = [
                        FuncKind::Plain { bounded: true },
                        FuncKind::Plain { bounded: false },
                        FuncKind::Behaviour,
                        FuncKind::Hook,
                        FuncKind::Detector,
                        FuncKind::Handler,
                    ][x % 6]
                }
                4 => {
                    if let Some(e) = pick(&mut m.events, i) {
                        match pick(&mut e.outputs, x) {
                            Some(o) => o.1 = ty,
                            None => e.outputs.push(("x".into(), ty)),
                        }
                    }
                }
                5 => {
                    if let Some(e) = pick(&mut m.events, i) {
                        match &mut e.source {
                            EventSource::Detector { func, inputs } => {
                                if x % 2 == 0 {
                                    *func = (x % (nf + 2)) as u32;
                                } else {
                                    inputs.push(small);
                                }
                            }
                            EventSource::Every { period_us } => *period_us = x as i64 % 3 - 1,
                            EventSource::At { time_us } => *time_us = x as i64,
                            EventSource::EveryFrom { period_us, from_us } => {
                                if x % 2 == 0 {
                                    *period_us = x as i64 % 3 - 1;
                                } else {
                                    *from_us = x as i64;
                                }
                            }
                            EventSource::None => {}
                        }
                    }
                }
                6 => {
                    if let Some(b) = pick(&mut m.behaviours, i) {
                        b.uses.push(small);
                    }
                }
                7 => {
                    if let Some(b) = pick(&mut m.behaviours, i) {
                        let f = Some((x % (nf + 1)) as u32);
                        match x % 3 {
                            0 => b.hooks.on_suspend = f,
                            1 => b.hooks.on_resume = f,
                            _ => b.hooks.on_quit = f,
                        }
                    }
                }
                8 => {
                    if let Some(r) = pick(&mut m.rules, i) {
                        if let Some(h) = pick(&mut r.handlers, x) {
                            match x % 3 {
                                0 => h.parent = Some(small),
                                1 => h.event = small,
                                _ => h.func = (x % (nf + 1)) as u32,
                            }
                        }
                    }
                }
                9 => {
                    if let Some(r) = pick(&mut m.rules, i) {
                        if x % 2 == 0 {
                            r.level = small;
                        } else {
                            r.preempts.push(small);
                        }
                    }
                }
                10 => {
                    if let Some(g) = pick(&mut m.globals, i) {
                        g.ty = ty;
                    }
                }
                11 => {
                    use rpl_bytecode::module::Const;
                    if let Some(k) = pick(&mut m.consts, i) {
                        *k = match x % 3 {
                            0 => Const::Int(x as i64),
                            1 => Const::Float(x as f64),
                            _ => Const::Str("z".repeat(x % 5)),
                        };
                    }
                }
                12 => {
                    if let Some(s) = pick(&mut m.sensors, i) {
                        s.ty = ty;
                    }
                }
                _ => m.sites = small,
            }
        }
    }
}

/// How far each case got.
#[derive(Debug, Default)]
struct Reach {
    cases: u32,
    decoded: u32,
    verified: u32,
    ran: u32,
    returned: u32,
    ticked: u32,
}

/// Loads, verifies and runs `m`; records how far it got. Never panics
/// unless the code under test does.
fn load_and_run(m: &Module, reach: &mut Reach) {
    reach.cases += 1;
    let bytes = rpl_bytecode::encode(m);
    let Ok(decoded) = rpl_bytecode::decode(&bytes) else {
        return;
    };
    reach.decoded += 1;
    let Ok(v) = verify(decoded) else { return };
    reach.verified += 1;
    let mut l = Linker::new();
    l.allow_missing = true;
    let Ok(mut inst) = Instance::new(v.clone(), l, Limits::default()) else {
        return;
    };
    let (mut ran, mut returned) = (false, false);
    for f in 0..v.module().funcs.len() {
        let args: Vec<Value> = v.module().funcs[f]
            .params
            .iter()
            .map(|&t| Value::zero(t))
            .collect();
        let Ok(mut t) = Thread::new(&v, f as u32, &args) else {
            continue;
        };
        let mut fuel = 5_000u64;
        while fuel > 0 {
            let before = fuel;
            let out = inst.run(&mut t, &mut fuel);
            ran |= fuel < before;
            match out {
                Outcome::Wait(_) | Outcome::WaitTick | Outcome::WaitSensor(_) => continue,
                Outcome::Async { .. } => t.complete_async(Value::Int(0)),
                Outcome::Finished(Some(_)) => {
                    returned = true;
                    break;
                }
                _ => break,
            }
        }
    }
    reach.ran += ran as u32;
    reach.returned += returned as u32;
    // And on the scheduler: every host-injectable event, every sensor
    // touched, a few ticks.
    let mut l = Linker::new();
    l.allow_missing = true;
    let Ok(mut vm) = Vm::new(v.clone(), l, Config::default()) else {
        return;
    };
    let m = v.module();
    let mut inputs = TickInputs::default();
    for (i, e) in m.events.iter().enumerate().skip(1) {
        inputs.events.push((
            rpl_vm::EventId(i as u32),
            e.outputs.iter().map(|o| Value::zero(o.1)).collect(),
        ));
    }
    for (i, s) in m.sensors.iter().enumerate() {
        inputs
            .sensors
            .push((rpl_vm::SensorId(i as u32), Value::zero(s.ty)));
    }
    let mut ok = 0;
    for t in 0..5 {
        let inp = if t == 0 {
            inputs.clone()
        } else {
            TickInputs::default()
        };
        if vm.tick(&inp).is_ok() {
            ok += 1;
        }
    }
    reach.ticked += (ok == 5) as u32;
}

#[test]
fn structured_mutations_reach_the_verifier_and_the_vm() {
    let seeds = seeds();
    // The seeds themselves reach every stage.
    let mut base = Reach::default();
    for s in &seeds {
        load_and_run(s, &mut base);
    }
    let n = seeds.len() as u32;
    assert_eq!(
        (base.verified, base.ran, base.ticked),
        (n, n, n),
        "{base:?}"
    );
    let reach = RefCell::new(Reach::default());
    let mut runner = TestRunner::new(PtConfig {
        cases: 3000,
        failure_persistence: None,
        ..PtConfig::default()
    });
    let strategy = (
        0..seeds.len(),
        prop::collection::vec(mutation(), 1..4),
        prop::bool::weighted(0.8),
    );
    runner
        .run(&strategy, |(seed, mutations, repair)| {
            let mut m = seeds[seed].clone();
            for mu in &mutations {
                apply(&mut m, mu);
            }
            // Repair the static bounds, as the byte-level test repairs the
            // checksum, so that code mutations reach the other rules.
            if repair {
                if let Ok(bounds) = rpl_bytecode::bound::compute_all(&m) {
                    for (f, b) in m.funcs.iter_mut().zip(bounds) {
                        f.bound = b;
                    }
                }
            }
            load_and_run(&m, &mut reach.borrow_mut());
            Ok(())
        })
        .expect("no panic");
    let r = reach.into_inner();
    println!("{r:?}");
    let share = |n: u32| n as f64 / r.cases as f64;
    assert!(share(r.decoded) >= 0.95, "{r:?}");
    // The verifier refuses most mutants, but a useful share are valid
    // programs and run: on the interpreter, returning values, and ticking.
    assert!(share(r.verified) >= 0.15, "{r:?}");
    assert!(
        share(r.verified) <= 0.9,
        "the mutations change too little: {r:?}"
    );
    assert!(share(r.ran) >= 0.10, "{r:?}");
    assert!(share(r.returned) >= 0.05, "{r:?}");
    assert!(share(r.ticked) >= 0.10, "{r:?}");
}
