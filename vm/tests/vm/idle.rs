//! Idle ticks: `Vm::next_due_tick` names the first tick with work of the
//! VM's own, and `Vm::advance_to` jumps to it and never past it.

use rpl_bytecode::Value;
use rpl_vm::{verify, Config, Linker, TickInputs, Vm};

fn vm(src: &str) -> Vm {
    let module = rpl_compiler::compile(src, "idle.rpl")
        .expect("compiles")
        .module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let config = Config {
        period_us: 10_000,
        ..Config::default()
    };
    Vm::new(verify(module).expect("verifies"), l, config).expect("links")
}

#[test]
fn the_next_due_tick_is_a_timer_or_a_wake_and_advance_stops_there() {
    let mut vm = vm("@T every 1s; $B { wait 250ms; } #@T { join $B; }");
    let none = TickInputs::default();
    assert_eq!(vm.next_due_tick(), 0, "the first tick runs the detectors");
    vm.tick(&none).expect("tick 0");
    assert_eq!(vm.next_due_tick(), 100, "`every 1s` at 10 ms a tick");
    assert_eq!(vm.advance_to(1_000), 100, "not past the timer");
    assert_eq!(vm.advance_to(50), 100, "nor backwards");
    let r = vm.tick(&none).expect("tick 100");
    assert!(!r.records.is_empty(), "the timer fired");
    // `$B` was joined and ran in the same tick: asleep for 25 ticks.
    assert_eq!(vm.next_due_tick(), 125, "its wake");
    assert_eq!(vm.advance_to(u64::MAX), 125);
    let r = vm.tick(&none).expect("tick 125");
    assert!(!r.records.is_empty(), "it woke and finished");
    assert_eq!(vm.next_due_tick(), 200, "the next timer");
}

#[test]
fn a_behaviour_in_wait_until_on_a_global_is_due_on_every_tick() {
    let mut vm = vm("var g: int = 0; @Go; $B { wait until g > 3; } #@Go { join $B; }");
    let none = TickInputs::default();
    vm.tick(&none).expect("tick 0");
    assert_eq!(vm.next_due_tick(), u64::MAX, "nothing scheduled");
    assert_eq!(vm.advance_to(500), 500);
    let mut go = TickInputs::default();
    go.events.push((rpl_vm::EventId(1), vec![]));
    vm.tick(&go).expect("join");
    for _ in 0..3 {
        assert_eq!(
            vm.next_due_tick(),
            vm.tick_number(),
            "it re-checks every tick"
        );
        vm.tick(&none).expect("tick");
    }
    assert_eq!(vm.advance_to(10_000), vm.tick_number(), "no jump");
}

/// A `wait until` whose condition reads one sensor and nothing else that
/// can change waits on the sensor: the VM is idle until an input changes
/// it, and then checks it again in that tick (semantics 2.4).
#[test]
fn a_behaviour_in_wait_until_on_a_sensor_waits_for_the_sensor() {
    let mut vm = vm("sensor s: int; @Go; $B { wait until s > 3; } #@Go { join $B; }");
    let none = TickInputs::default();
    vm.tick(&none).expect("tick 0");
    let mut go = TickInputs::default();
    go.events.push((rpl_vm::EventId(1), vec![]));
    vm.tick(&go).expect("join");
    assert_eq!(vm.next_due_tick(), u64::MAX, "parked on `s`");
    assert_eq!(vm.advance_to(500), 500);
    let set = |v: i64| TickInputs {
        sensors: vec![(rpl_vm::SensorId(0), Value::Int(v))],
        ..TickInputs::default()
    };
    // A change that keeps the condition false: checked, still waiting;
    // checked in the next tick too (a sensor that just changed is likely
    // to change again), then left parked while the value holds.
    let r = vm.tick(&set(2)).expect("s = 2");
    assert_eq!(r.stats.threads_run, 1, "checked once");
    let r = vm.tick(&set(2)).expect("s = 2 again");
    assert_eq!(
        r.stats.threads_run, 1,
        "checked in the tick after the change"
    );
    for _ in 0..3 {
        let r = vm.tick(&set(2)).expect("s = 2 still");
        assert_eq!(r.stats.threads_run, 0, "not checked");
    }
    let module = vm.module().clone();
    let r = vm.tick(&set(5)).expect("s = 5");
    assert_eq!(r.stats.threads_run, 1);
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("\"to\":\"running\"") && l.contains("woke")),
        "it woke in the tick of the change: {lines:?}"
    );
}

#[test]
fn an_event_emitted_for_the_next_tick_is_due_then() {
    let mut vm = vm("@A; @B; #@A { emit B; } #@B { }");
    let none = TickInputs::default();
    vm.tick(&none).expect("tick 0");
    let mut a = TickInputs::default();
    a.events.push((rpl_vm::EventId(1), vec![]));
    vm.tick(&a).expect("tick 1");
    assert_eq!(vm.next_due_tick(), 2, "`@B` is collected on tick 2");
    let r = vm.tick(&none).expect("tick 2");
    assert!(!r.records.is_empty());
    assert_eq!(vm.next_due_tick(), u64::MAX);
}

/// With the checks off, an idle `Vm::tick` skips the phases; with them on
/// (the default in this debug build) it runs them and checks they did
/// nothing. Both give the same reports, tick for tick.
#[test]
fn an_idle_tick_reports_what_running_its_phases_reports() {
    let src = "sensor s: int; @T every 70ms; @Hi [s] { when s > 1 { fire(); } }
        $B { wait 130ms; log(\"woke\"); } $C { wait until s > 2; log(\"high\"); }
        #@T { join $B; } #@Hi { join $C; }";
    let mut fast = vm(src);
    fast.set_invariant_checks(false);
    let mut full = vm(src);
    let m = full.module().clone();
    let mut idle = 0;
    for t in 0..600u64 {
        let mut i = TickInputs::default();
        if t % 97 == 5 {
            i.sensors.push((
                rpl_vm::SensorId(0),
                rpl_bytecode::Value::Int((t % 4) as i64),
            ));
        }
        if i.is_empty() && full.next_due_tick() > t {
            idle += 1;
        }
        let records = |vm: &mut Vm| -> Vec<String> {
            let r = vm.tick(&i).expect("tick");
            r.records.iter().map(|r| r.to_json(&m)).collect()
        };
        assert_eq!(records(&mut fast), records(&mut full), "tick {t}");
        assert_eq!(fast.next_due_tick(), full.next_due_tick(), "tick {t}");
    }
    assert!(idle > 300, "only {idle} idle ticks");
}

/// A host that writes every sensor every tick, with the values they have,
/// changes nothing: the tick is idle (debug builds run its phases and
/// check that it was; release builds skip them). A float is compared by
/// its bits, so a NaN written again is no change; a changed value is one.
#[test]
fn unchanged_sensor_writes_leave_a_tick_idle() {
    // With the checks, the phases run and are checked idle; without, the
    // idle path is what runs.
    unchanged_writes(true);
    unchanged_writes(false);
}

fn unchanged_writes(checks: bool) {
    let mut vm = vm("sensor f: float; sensor t: string; sensor b: bool;
        @Moved [f] { when f > 1.0 { fire(); } } @Go;
        @Below [f] { when 1.0 / f < 0.0 { fire(); } }
        @Off [b] { when !b { fire(); } }
        $B { wait 24h; } #@Go { join $B; } #@Moved { log(\"moved\"); }
        #@Below { log(\"below\"); } #@Off { log(\"off\"); }");
    vm.set_invariant_checks(checks);
    vm.tick(&TickInputs::default()).expect("tick 0");
    let mut go = TickInputs::default();
    go.events.push((rpl_vm::EventId(2), vec![]));
    vm.tick(&go).expect("join");
    let text = Value::from("idle");
    let write = |f: f64| TickInputs {
        sensors: vec![
            (rpl_vm::SensorId(0), Value::Float(f)),
            (rpl_vm::SensorId(1), text.clone()),
            (rpl_vm::SensorId(2), Value::Int(1)),
        ],
        ..TickInputs::default()
    };
    let r = vm.tick(&write(f64::NAN)).expect("first write");
    assert!(r.records.is_empty());
    let due = vm.next_due_tick();
    for _ in 0..3 {
        let r = vm.tick(&write(f64::NAN)).expect("the same again");
        assert!(r.records.is_empty(), "{:?}", r.records);
        assert_eq!((r.stats.instructions, r.stats.bounded_instructions), (0, 0));
    }
    assert_eq!(vm.next_due_tick(), due, "still nothing due but the wake");
    let module = vm.module().clone();
    let r = vm.tick(&write(2.0)).expect("a change");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
    assert!(lines.iter().any(|l| l.contains("moved")), "{lines:?}");
    // -0.0 after 0.0 is a change (the bits differ), though `==` holds.
    vm.tick(&write(0.0)).expect("zero");
    let r = vm.tick(&write(-0.0)).expect("the other zero");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
    assert!(lines.iter().any(|l| l.contains("below")), "{lines:?}");
    // A changed int (the bool) is a change too.
    let off = TickInputs {
        sensors: vec![(rpl_vm::SensorId(2), Value::Int(0))],
        ..TickInputs::default()
    };
    let r = vm.tick(&off).expect("the bool off");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&module)).collect();
    assert!(lines.iter().any(|l| l.contains("\"off\"")), "{lines:?}");
    // A write of the wrong type is refused, equal or not.
    let bad = TickInputs {
        sensors: vec![(rpl_vm::SensorId(1), Value::Int(1))],
        ..TickInputs::default()
    };
    assert!(vm.tick(&bad).is_err());
    let unknown = TickInputs {
        sensors: vec![(rpl_vm::SensorId(9), Value::Int(1))],
        ..TickInputs::default()
    };
    assert!(vm.tick(&unknown).is_err());
}

/// A parked `wait until` and a hold: a change of its sensor while it is
/// suspended is checked when it is resumed; a suspension and resumption
/// with no change wake nothing (semantics 2.3).
#[test]
fn a_parked_wait_until_sees_a_change_made_while_it_was_held() {
    for checks in [true, false] {
        let mut vm = vm("sensor s: int; @Go; @Hold; @Free;
            $B { wait until s > 3; log(\"up\"); }
            #@Go { join $B; @Hold { suspend $B; } @Free { resume $B; } }");
        vm.set_invariant_checks(checks);
        let module = vm.module().clone();
        let ev = |vm: &Vm, name: &str| vm.event(name).expect("event");
        let (go, hold, free) = (ev(&vm, "Go"), ev(&vm, "Hold"), ev(&vm, "Free"));
        let on = |e| {
            let mut i = TickInputs::default();
            i.emit(e, vec![]);
            i
        };
        let set = |v: i64| TickInputs {
            sensors: vec![(rpl_vm::SensorId(0), Value::Int(v))],
            ..TickInputs::default()
        };
        let lines = |vm: &mut Vm, i: &TickInputs| -> Vec<String> {
            let r = vm.tick(i).expect("tick");
            r.records.iter().map(|x| x.to_json(&module)).collect()
        };
        vm.tick(&TickInputs::default()).expect("tick 0");
        lines(&mut vm, &on(go));
        // Held and freed with no change: nothing runs it.
        lines(&mut vm, &on(hold));
        lines(&mut vm, &on(free));
        let r = vm.tick(&TickInputs::default()).expect("tick");
        assert_eq!(
            r.stats.threads_run, 0,
            "checks {checks}: a hold alone wakes nothing"
        );
        // Held, changed, freed: checked when freed.
        lines(&mut vm, &on(hold));
        let held = lines(&mut vm, &set(5));
        assert!(!held.iter().any(|l| l.contains("up")), "{held:?}");
        let freed = lines(&mut vm, &on(free));
        assert!(
            freed.iter().any(|l| l.contains("\"up\"")),
            "checks {checks}: it saw the change when freed: {freed:?}"
        );
    }
}

/// Writes straight into the VM (`Vm::write`): an unchanged one is
/// nothing, a changed one is an input of the next tick (which is then
/// due), the tick's own inputs win over it, and a refused tick keeps it.
#[test]
fn sensor_writes_into_the_vm_are_the_next_ticks_inputs() {
    let mut vm = vm(
        "sensor level: float; sensor label: string; var seen: float = 0.0;
        @Low [level] { when level < 0.2 { fire(); } }
        #@Low { seen = level; }",
    );
    let level = vm.sensor::<f64>("level").expect("level");
    let label = vm.sensor::<rpl_bytecode::Str>("label").expect("label");
    let none = TickInputs::default();
    vm.tick(&none).expect("tick 0");
    vm.tick(&none).expect("tick 1");
    // Unchanged: nothing staged, the tick idle.
    vm.write(level, 0.0_f64.max(0.0));
    vm.write(label, rpl_bytecode::Str::unmetered(""));
    assert!(vm.staged().sensors.is_empty());
    assert!(vm.tick(&none).expect("tick 2").records.is_empty());
    // Changed: staged, due now, not jumped over.
    vm.write(level, 0.9);
    assert_eq!(vm.staged().sensors.len(), 1);
    assert_eq!(vm.next_due_tick(), vm.tick_number());
    assert_eq!(
        vm.advance_to(1_000),
        vm.tick_number(),
        "a staged write is not skipped"
    );
    vm.tick(&none).expect("tick 3");
    assert_eq!(vm.read(level), Some(0.9));
    assert!(vm.staged().sensors.is_empty());
    // A later write replaces an earlier one; a write back to the value
    // held changes nothing.
    vm.write(level, 0.1);
    vm.write(level, 0.9);
    assert!(vm.tick(&none).expect("tick 4").records.is_empty());
    // The tick's own inputs win over a staged write of the same sensor.
    vm.write(level, 0.5);
    let mut inputs = TickInputs::default();
    inputs.set(level, 0.1);
    let r = vm.tick(&inputs).expect("tick 5");
    assert!(!r.records.is_empty(), "the detector fired on 0.1");
    assert_eq!(vm.read(level), Some(0.1));
    assert_eq!(vm.global_value::<f64>("seen"), Ok(0.1));
    // A refused tick keeps the writes staged, and applies nothing.
    vm.write(level, 0.7);
    let mut bad = TickInputs::default();
    bad.sensors.push((rpl_vm::SensorId(9), Value::Int(0)));
    assert!(vm.tick(&bad).is_err());
    assert_eq!(vm.read(level), Some(0.1));
    assert_eq!(vm.staged().sensors.len(), 1);
    vm.tick(&none).expect("tick 6");
    assert_eq!(vm.read(level), Some(0.7));
}
