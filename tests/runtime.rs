//! The real-time runtime: inputs from another thread, clean shutdown.

use rpl::runtime::{Input, Runtime};
use rpl::{Config, Linker, Value, Vm};
use std::time::Duration;

const SRC: &str = "sensor button: bool;
    @Press [button] { when button { fire(); } }
    @Ping (n: int);
    $React { }
    #@Press { join $React; }";

fn vm() -> Vm {
    let module = rpl::compile(SRC, "rt.rpl").expect("compiles").module;
    let mut l = Linker::new();
    l.allow_missing = true;
    Vm::new(
        rpl::verify(module).expect("verifies"),
        l,
        Config {
            period_us: 2_000,
            ..Config::default()
        },
    )
    .expect("links")
}

#[test]
fn an_input_from_another_thread_takes_effect_on_the_next_tick() {
    let rt = Runtime::spawn(vm(), Duration::from_millis(20));
    let m = rpl::compile(SRC, "rt.rpl").expect("compiles").module;
    // Wait for a few ticks, take the latest, then press from another thread.
    let mut last = 0;
    for _ in 0..3 {
        last = rt
            .outputs()
            .recv_timeout(Duration::from_secs(5))
            .expect("ticking")
            .tick;
    }
    while let Ok(out) = rt.outputs().try_recv() {
        last = out.tick;
    }
    let inputs = rt.inputs();
    std::thread::spawn(move || assert!(inputs.send(Input::Sensor(0, Value::Int(1)))))
        .join()
        .expect("sender");
    let mut seen = None;
    for _ in 0..50 {
        let out = rt
            .outputs()
            .recv_timeout(Duration::from_secs(5))
            .expect("ticking");
        if out
            .records
            .iter()
            .any(|r| r.to_json(&m).contains("\"event\":\"Press\""))
        {
            seen = Some(out.tick);
            break;
        }
    }
    let seen = seen.expect("the press was detected");
    // Tick `last + 1` takes it unless it had already begun (it drains the
    // channel when it starts); then `last + 2` does.
    assert!(
        seen == last + 1 || seen == last + 2,
        "sent after tick {last}, seen at {seen}"
    );
    // The stats count every tick that ran, and at least those we saw.
    let stats = rt.stats();
    assert!(
        stats.ticks > seen,
        "{} ticks counted, tick {seen} seen",
        stats.ticks
    );
    assert!(stats.overruns <= stats.ticks);
    let (vm, _) = rt.shutdown();
    assert_eq!(
        vm.expect("the VM comes back").sensor(0),
        Some(&Value::Int(1))
    );
}

#[test]
fn shutdown_loses_nothing_the_host_sent() {
    let rt = Runtime::spawn(vm(), Duration::from_millis(5));
    let m = rpl::compile(SRC, "rt.rpl").expect("compiles").module;
    let ping = m.event("Ping").expect("Ping");
    let inputs = rt.inputs();
    for n in 0..200 {
        assert!(inputs.send(Input::Event(ping, vec![Value::Int(n)])));
    }
    // Host misuse is reported, not fatal, and does not take the rest down.
    assert!(inputs.send(Input::Event(ping, vec![Value::from("not an int")])));
    assert!(inputs.send(Input::Sensor(99, Value::Int(1))));
    let outputs = rt.outputs().clone();
    let (vm, stats) = rt.shutdown();
    assert!(vm.is_some());
    let mut pings = Vec::new();
    let mut refused = 0;
    while let Ok(out) = outputs.try_recv() {
        refused += out.refused.len();
        for r in &out.records {
            let j = r.to_json(&m);
            if j.contains("\"event\":\"Ping\"") {
                pings.push(j);
            }
        }
    }
    assert_eq!(pings.len(), 200, "every injected event was dispatched");
    assert_eq!(refused, 2);
    assert!(stats.ticks >= 1);
    assert!(
        pings[0].contains("\"args\":[0]") && pings[199].contains("\"args\":[199]"),
        "in arrival order"
    );
}

#[test]
fn slow_externs_are_measured_and_reported_as_overruns() {
    use rpl::runtime::ExternTimer;
    use rpl::{TickInputs, Type};
    let src =
        "extern fn fast(); extern fn slow(); @Go; $B { fast(); slow(); slow(); } #@Go { join $B; }";
    let module = rpl::compile(src, "t.rpl").expect("compiles").module;
    let timer = ExternTimer::new(Duration::from_millis(5));
    let mut l = Linker::new();
    l.func(
        "fast",
        &[],
        Type::Unit,
        timer.wrap("fast", |_| Ok(Value::Int(0))),
    );
    l.func(
        "slow",
        &[],
        Type::Unit,
        timer.wrap("slow", |_| {
            std::thread::sleep(Duration::from_millis(12));
            Ok(Value::Int(0))
        }),
    );
    let mut vm =
        Vm::new(rpl::verify(module).expect("verifies"), l, Config::default()).expect("links");
    let go = vm.module().event("Go").expect("Go");
    vm.tick(&TickInputs {
        events: vec![(go, vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    let s = timer.stats();
    assert_eq!((s["fast"].calls, s["fast"].overruns), (1, 0));
    assert_eq!((s["slow"].calls, s["slow"].overruns), (2, 2));
    assert!(s["slow"].worst >= Duration::from_millis(12));
}
