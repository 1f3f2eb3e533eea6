//! No sequence of public calls can make the VM panic: a proptest drives
//! the embedding API at random, with indices, values, tickets, names and
//! threads that belong to another program, and checks every misuse comes
//! back as an error (and the VM's invariants still hold).

use proptest::prelude::*;
use rpl_bytecode::Value;
use rpl_vm::{Config, Instance, Limits, Linker, Thread, TickInputs, Vm};

const A: &str = "sensor s: int; sensor f: float; sensor name: string; @E (n: int);
    extern fn ext(n: int) -> int; extern async fn slow(x: float) -> bool;
    var g: int = 1;
    @D [s] { when s > 2 { fire(); } }
    $B(n: int) { let ok = slow(1.5); g = ext(n); wait 10ms; }
    fn sq(x: int) -> int { return x * x; }
    #@D { join $B(3); } #@E(n) { join $B(n); }";
const B: &str = "sensor t: bool; @Go; $W { loop { wait 5ms; } } #@Go { join $W; }
    fn one() -> float { return 1.0; }";

fn program(src: &str) -> rpl_vm::Verified {
    rpl_vm::verify(
        rpl_compiler::compile(src, "p.rpl")
            .expect("compiles")
            .module,
    )
    .expect("verifies")
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<i64>().prop_map(Value::Int),
        (0i64..4).prop_map(Value::Int),
        any::<f64>().prop_map(Value::Float),
        "[a-z]{0,4}".prop_map(|s| Value::from(s.as_str())),
    ]
}

#[derive(Clone, Debug)]
enum Op {
    Sensor(u32, Value),
    Event(u32, Vec<Value>),
    Complete(u64, Option<Value>),
    Tick,
    Query(u32),
    Handle(String),
    CrossHandle,
    Call(String, Vec<Value>),
    ForeignThread(u32),
    NewThread(u32, Vec<Value>),
}

fn op() -> impl Strategy<Value = Op> {
    let name = prop_oneof![
        Just("s".to_owned()),
        Just("f".to_owned()),
        Just("name".to_owned()),
        Just("t".to_owned()),
        Just("sq".to_owned()),
        Just("one".to_owned()),
        Just("nope".to_owned()),
        Just("B".to_owned()),
        Just("".to_owned()),
    ];
    prop_oneof![
        (0u32..5, value()).prop_map(|(s, v)| Op::Sensor(s, v)),
        (0u32..5, prop::collection::vec(value(), 0..3)).prop_map(|(e, a)| Op::Event(e, a)),
        (0u64..6, prop::option::of(value())).prop_map(|(t, v)| Op::Complete(t, v)),
        Just(Op::Tick),
        Just(Op::Tick),
        (0u32..8).prop_map(Op::Query),
        name.clone().prop_map(Op::Handle),
        Just(Op::CrossHandle),
        (name, prop::collection::vec(value(), 0..3)).prop_map(|(n, a)| Op::Call(n, a)),
        (0u32..8).prop_map(Op::ForeignThread),
        (0u32..10, prop::collection::vec(value(), 0..3)).prop_map(|(f, a)| Op::NewThread(f, a)),
    ]
}

fn linker() -> Linker {
    let mut l = Linker::new();
    l.func_wrap("ext", |n: i64| n.wrapping_mul(2));
    l.async_func(
        "slow",
        &[rpl_bytecode::Type::Float],
        rpl_bytecode::Type::Bool,
    );
    l
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    #[test]
    fn no_sequence_of_public_calls_panics(ops in prop::collection::vec(op(), 1..40)) {
        let pa = program(A);
        let pb = program(B);
        let mut vm = Vm::new(pa.clone(), linker(), Config::default()).expect("links");
        let other = Vm::new(pb.clone(), Linker::new(), Config::default()).expect("links");
        let mut inst = Instance::new(pb.clone(), Linker::new(), Limits::default()).expect("links");
        let mut inputs = TickInputs::default();
        let (mut refused, mut ticks) = (0u32, 0u32);
        for op in ops {
            match op {
                Op::Sensor(s, v) => inputs.sensors.push((rpl_vm::SensorId(s), v)),
                Op::Event(e, a) => inputs.events.push((rpl_vm::EventId(e), a)),
                Op::Complete(t, v) => inputs.completions.push((t, v.ok_or_else(|| "failed".to_owned()))),
                Op::Tick => {
                    // Either the whole tick is refused, or it runs.
                    let checked = vm.check_inputs(&inputs).is_ok();
                    match vm.tick(&inputs) {
                        Ok(_) => { prop_assert!(checked); ticks += 1; }
                        Err(e) => { prop_assert!(!checked); prop_assert!(!e.to_string().is_empty()); refused += 1; }
                    }
                    inputs.clear();
                    prop_assert_eq!(vm.check_invariants(), Ok(()));
                }
                Op::Query(i) => {
                    let _ = (vm.state(rpl_vm::BehId(i)), vm.level(rpl_vm::BehId(i)), vm.joined_by(rpl_vm::BehId(i)), vm.owners(rpl_vm::BehId(i)), vm.global(rpl_vm::GlobalId(i)),
                        vm.holder(rpl_vm::ResourceId(i)), vm.rule_live(rpl_vm::RuleId(i)), vm.sensor_value(rpl_vm::SensorId(i)));
                }
                Op::Handle(n) => {
                    let _ = (vm.sensor::<i64>(&n), vm.sensor::<f64>(&n), vm.sensor::<bool>(&n),
                        vm.sensor::<String>(&n), vm.event(&n), vm.behaviour(&n));
                    let _ = vm.context::<u8>().is_some();
                    let _ = vm.context_mut::<()>().is_some();
                }
                Op::CrossHandle => {
                    // A handle of another program: refused at the tick, not a panic.
                    if let Ok(t) = other.sensor::<bool>("t") {
                        let _ = vm.read(t);
                        inputs.set(t, true);
                    }
                }
                Op::Call(n, a) => {
                    let _ = inst.call(&n, &a);
                }
                Op::ForeignThread(f) => {
                    // A thread of program A run on an instance of program B.
                    if let Ok(mut t) = Thread::new(&pa, f, &[Value::Int(2)]) {
                        let mut fuel = 1000;
                        let out = inst.run(&mut t, &mut fuel);
                        prop_assert!(matches!(out, rpl_vm::Outcome::Faulted(_)), "{:?}", out);
                    }
                }
                Op::NewThread(f, a) => {
                    if let Ok(mut t) = Thread::new(&pb, f, &a) {
                        let mut fuel = 1000;
                        let _ = inst.run(&mut t, &mut fuel);
                        t.complete_async(Value::Int(1));
                    }
                }
            }
        }
        let _ = (refused, ticks);
    }
}
