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
    let read = |vm: &Vm, g: u32| match vm.global(rpl_vm::GlobalId(g)) {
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

/// A behaviour that a `>>` rule's end makes running at the end of a tick
/// runs in that tick: the `preemption ended` record and its next
/// instruction (here a call) share a tick, and it runs once in it.
#[test]
fn a_preemption_that_ends_lets_its_behaviour_run_in_the_same_tick() {
    let src = "
extern fn mark(n: int);
sensor go: bool;
@Start; @Alarm;
var n: int = 0;
$Work { wait until go; mark(2); loop { n += 1; wait until false; } }
$Siren { wait 20ms; }
#@Start { join $Work; }
#(>>(Start)) @Alarm { join $Siren; }
";
    let mut vm = vm(src);
    let module = vm.module().clone();
    let (start, alarm) = (vm.event("Start").unwrap(), vm.event("Alarm").unwrap());
    let go = vm.sensor::<bool>("go").expect("sensor");
    let mut inputs = TickInputs::default();
    inputs.emit(start, vec![]);
    vm.tick(&inputs).expect("tick");
    let mut inputs = TickInputs::default();
    inputs.emit(alarm, vec![]);
    vm.tick(&inputs).expect("tick");
    // While it is preempted, what it waits for comes true.
    let mut inputs = TickInputs::default();
    inputs.set(go, true);
    let mut seen = Vec::new();
    for tick in 2..8 {
        let r = vm.tick(&inputs).expect("tick");
        let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
        vm.check_invariants().expect("invariants");
        let ended = lines
            .iter()
            .position(|l| l.contains("\"preemption ended\""));
        let call = lines.iter().position(|l| l.contains("\"kind\":\"call\""));
        if let Some(e) = ended {
            let c = call.unwrap_or_else(|| panic!("tick {tick}: no call after {lines:#?}"));
            assert!(e < c, "traced running, then runs: {lines:#?}");
            seen.push(tick);
        } else {
            assert_eq!(call, None, "tick {tick}: it runs only once resumed");
        }
    }
    assert_eq!(seen.len(), 1, "resumed once");
    assert_eq!(
        vm.global(rpl_vm::GlobalId(0)),
        Some(&rpl_bytecode::Value::Int(1)),
        "ran once"
    );
}

/// The end of a tick runs only what has not run in it: a behaviour that
/// spent its slice is still ready then, and waits for the next tick.
#[test]
fn a_behaviour_runs_at_most_once_a_tick() {
    let src = "
@Go; @Start; @Alarm;
var spins: int = 0;
var free: int = 0;
$Free { loop { free += 1; } }
$Spin { loop { spins += 1; } }
$Siren { wait 20ms; }
#@Go { join $Free; }
#@Start { join $Spin; }
#(>>(Start)) @Alarm { join $Siren; }
";
    let mut vm = vm(src);
    let module = vm.module().clone();
    let ev = |vm: &Vm, n: &str| vm.event(n).expect("event");
    let (go, start, alarm) = (ev(&vm, "Go"), ev(&vm, "Start"), ev(&vm, "Alarm"));
    let mut inputs = TickInputs::default();
    inputs.emit(go, vec![]).emit(start, vec![]);
    vm.tick(&inputs).expect("tick");
    let mut inputs = TickInputs::default();
    inputs.emit(alarm, vec![]);
    let slice = Config::default().slice;
    let mut ended = 0;
    for tick in 1..8 {
        let r = vm.tick(&inputs).expect("tick");
        inputs = TickInputs::default();
        let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
        let (run, used) = (r.stats.threads_run, r.stats.instructions);
        if lines.iter().any(|l| l.contains("\"preemption ended\"")) {
            ended += 1;
            // Siren ends and Spin comes back at the end of the tick, and
            // runs then; Free, which spent its slice earlier in the tick,
            // is still ready but does not run again.
            assert_eq!(run, 3, "tick {tick}: Siren, Free, Spin: {lines:#?}");
            assert!(used <= 2 * slice + 100, "tick {tick}: {used} instructions");
        }
        vm.check_invariants().expect("invariants");
    }
    assert_eq!(ended, 1);
}
