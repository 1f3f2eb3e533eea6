//! The case study's day, debugged: break on `@BatteryLow`, step into
//! `$BatteryCharging`, read `battery`, step back to the detector that
//! fired it; every position and value checked against the trace.

use rpl_debug::{Breakpoint, Move, Session, Why};
use rpl_harness::record::{record_run, Record};
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;
use rpl_vm::probe::Runner as Who;
use serde_json::Value as Json;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn session(program: &str, scenario: &str) -> Session {
    let src = std::fs::read_to_string(format!("{ROOT}/{program}")).expect("program");
    let module = rpl_compiler::compile(&src, program)
        .expect("compiles")
        .module;
    let verified = rpl_vm::verify(module).expect("verifies");
    let text = std::fs::read_to_string(format!("{ROOT}/{scenario}")).expect("scenario");
    let sc = Scenario::parse(&text, scenario, verified.module()).expect("scenario parses");
    let mut runner = Runner::new(verified.clone(), sc, rpl_vm::Config::default()).expect("links");
    let rec = record_run(&mut runner, program).expect("records");
    let rec = Record::parse(&rec).expect("record parses");
    Session::new(verified, rec).expect("session")
}

/// The record's trace lines of `tick`, parsed.
fn trace(s: &Session, tick: u64) -> Vec<Json> {
    s.record()
        .outs_of(tick)
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect()
}

fn top(s: &Session) -> (String, String, u32) {
    let snap = s.snapshot();
    let t = &snap.threads[0];
    let f = &t.frames[0];
    (t.name.clone(), f.name.clone(), f.line)
}

#[test]
fn break_on_battery_low_step_into_charging_and_back_to_the_detector() {
    let mut s = session(
        "examples/elder_assistant.rpl",
        "examples/elder_assistant.toml",
    );
    let m = s.module().clone();
    s.breakpoints
        .list
        .push(Breakpoint::parse(&m, &s.record().config, "@BatteryLow").expect("a breakpoint"));
    let stop = s.forward(Move::Continue).expect("runs");
    assert_eq!(stop.why, Why::Breakpoint("@BatteryLow".into()));
    let tick = stop.pos.tick;
    // The trace says the event occurred then, from its detector, with the
    // battery's level.
    let fired = trace(&s, tick)
        .into_iter()
        .find(|r| r["kind"] == "event" && r["event"] == "BatteryLow")
        .expect("the trace has the event at that tick");
    assert_eq!(fired["source"], "detector");
    let level = fired["args"][0].as_f64().expect("a level");
    assert!(level < 0.2);
    assert_eq!(stop.who, Some(Who::Bounded));
    assert_eq!(top(&s), ("rules".into(), "@BatteryLow.detector".into(), 60));
    // At the `fire`, the sensor reads what the event carries.
    let battery = |s: &Session| {
        let v = s
            .snapshot()
            .sensors
            .iter()
            .find(|v| v.name == "battery")
            .expect("battery")
            .clone();
        match v.value {
            rpl_bytecode::Value::Float(x) => x,
            other => panic!("battery is {other:?}"),
        }
    };
    assert_eq!(battery(&s), level);
    let detector_at = s.pos();

    // Into the rules that handle it: T3's first rule, then the second.
    let stop = s.forward(Move::StepIn).expect("steps");
    assert_eq!(stop.pos.tick, tick);
    assert_eq!(top(&s).2, 172, "the first @BatteryLow rule: {:?}", top(&s));
    s.forward(Move::StepOver).expect("steps");
    assert_eq!(top(&s).2, 173, "the rule that joins $BatteryCharging");
    let join_at = s.pos();

    // Step into the join: $BatteryCharging's first line, the same tick.
    let stop = s.forward(Move::StepIn).expect("steps");
    let (thread, frame, line) = top(&s);
    assert_eq!(
        (thread.as_str(), frame.as_str(), line),
        ("BatteryCharging", "$BatteryCharging", 132)
    );
    assert!(matches!(stop.who, Some(Who::Behaviour(_))));
    assert_eq!(
        stop.pos.tick, tick,
        "joined and run in the tick of the event"
    );
    // The trace agrees: $BatteryCharging went from inactive to running
    // in that tick, joined by the rule.
    assert!(trace(&s, tick).iter().any(|r| r["kind"] == "state"
        && r["behaviour"] == "BatteryCharging"
        && r["to"] == "running"));
    assert_eq!(battery(&s), level, "read `battery` inside $BatteryCharging");
    let state = &s.snapshot().threads[0].state;
    assert_eq!(*state, "running");
    let charging_at = s.pos();

    // And back: to the join that started it, then the detector.
    let stop = s.back(Move::StepIn).expect("steps back");
    assert_eq!(stop.why, Why::Step);
    // The `join` itself: on the rule's line, before $BatteryCharging ran.
    assert!(stop.pos >= join_at && stop.pos < charging_at, "{stop:?}");
    assert_eq!(top(&s).2, 173, "back at the join: {:?}", top(&s));
    assert_eq!(s.stop().map(|x| x.stop.who), Some(Who::Bounded));
    s.back(Move::StepIn).expect("steps back");
    assert_eq!(top(&s).2, 172);
    let stop = s.back(Move::StepIn).expect("steps back");
    assert_eq!(top(&s), ("rules".into(), "@BatteryLow.detector".into(), 60));
    assert!(stop.pos <= detector_at);
    // A reverse continue from later lands on the same `fire`.
    s.goto(join_at).expect("goto");
    let stop = s.back(Move::Continue).expect("reverse continue");
    assert_eq!(stop.why, Why::Breakpoint("@BatteryLow".into()));
    assert_eq!(stop.pos, detector_at);
}
