//! Arbitration while a `>>` rule is live looks only at the behaviours a
//! rule can preempt (owned by a rule some `>>` names) and at resources'
//! users: the others keep running, whatever the crowd's size, and those a
//! live `>>` covers are preempted and come back, as before.

use rpl_vm::{verify, Config, Linker, State, TickInputs, Vm};

fn vm(src: &str) -> Vm {
    let module = rpl_compiler::compile(src, "arbitration.rpl")
        .expect("compiles")
        .module;
    let mut l = Linker::new();
    l.allow_missing = true;
    Vm::new(verify(module).expect("verifies"), l, Config::default()).expect("links")
}

const SRC: &str = "
var crowd: int = 0;
var work: int = 0;
@Go; @Start; @Alarm; @Calm;
$C0 { loop { crowd += 1; wait 10ms; } }
$C1 { loop { crowd += 1; wait 10ms; } }
$Work { loop { work += 1; wait 10ms; } }
$Both { loop { wait 10ms; } }
$Siren { wait until false; }
#@Go { join $C0; join $C1; }
#@Start { join $Work; join $Both; }
#@Calm { join $Both; }
#(>>(Start)) @Alarm { join $Siren; @Calm { quit $Siren; } }
";

#[test]
fn a_live_preemptor_holds_what_it_covers_and_nothing_else() {
    let mut vm = vm(SRC);
    let ev = |vm: &Vm, n: &str| vm.event(n).expect("event");
    let (go, start, alarm, calm) = (
        ev(&vm, "Go"),
        ev(&vm, "Start"),
        ev(&vm, "Alarm"),
        ev(&vm, "Calm"),
    );
    let beh = |vm: &Vm, n: &str| vm.behaviour(n).expect("behaviour");
    let (work, both, c0) = (beh(&vm, "Work"), beh(&vm, "Both"), beh(&vm, "C0"));
    let mut inputs = TickInputs::default();
    inputs.emit(go, vec![]).emit(start, vec![]);
    vm.tick(&inputs).expect("tick");
    // `$Both` is also owned by `@Calm`'s rule, which no `>>` names.
    let mut inputs = TickInputs::default();
    inputs.emit(calm, vec![]);
    vm.tick(&inputs).expect("tick");
    let mut inputs = TickInputs::default();
    inputs.emit(alarm, vec![]);
    vm.tick(&inputs).expect("tick");
    let none = TickInputs::default();
    let read = |vm: &Vm, g: u32| match vm.global(g) {
        Some(rpl_bytecode::Value::Int(n)) => *n,
        other => panic!("{other:?}"),
    };
    let (crowd0, work0) = (read(&vm, 0), read(&vm, 1));
    for _ in 0..5 {
        vm.tick(&none).expect("tick");
        vm.check_invariants().expect("invariants");
    }
    assert_eq!(
        vm.state_of(work),
        State::Preempted,
        "covered by the live `>>`"
    );
    assert_ne!(
        vm.state_of(both),
        State::Preempted,
        "an owner the `>>` does not cover"
    );
    assert_ne!(vm.state_of(c0), State::Preempted);
    assert_eq!(read(&vm, 1), work0, "the preempted one does not run");
    assert_eq!(read(&vm, 0), crowd0 + 10, "the crowd runs: two a tick");
    // The preemptor ends (`@Calm` quits `$Siren`): `$Work` comes back.
    let mut inputs = TickInputs::default();
    inputs.emit(calm, vec![]);
    vm.tick(&inputs).expect("tick");
    vm.tick(&none).expect("tick");
    vm.check_invariants().expect("invariants");
    assert_ne!(vm.state_of(work), State::Preempted);
    vm.tick(&none).expect("tick");
    assert!(read(&vm, 1) > work0, "it runs again");
}
