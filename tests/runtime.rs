//! The real-time runtime: inputs from another thread, bounded queues,
//! clean shutdown, initial inputs, live queries, contained host panics.

use rpl::runtime::{Input, Runtime, RuntimeError, SendError};
use rpl::{Config, Linker, Value, Vm};
use std::time::Duration;

const SRC: &str = "sensor button: bool;
    @Press [button] { when button { fire(); } }
    @Ping (n: int);
    $React { }
    #@Press { join $React; }";

fn vm_of(src: &str, period_us: i64, linker: Linker) -> Vm {
    let module = rpl::compile(src, "rt.rpl").expect("compiles").module;
    Vm::new(
        rpl::verify(module).expect("verifies"),
        linker,
        Config {
            period_us,
            ..Config::default()
        },
    )
    .expect("links")
}

fn lenient() -> Linker {
    let mut l = Linker::new();
    l.allow_missing = true;
    l
}

/// Waits until the runtime has run `n` ticks (at most 30 s).
fn wait_for_ticks(rt: &Runtime, n: u64) {
    wait_for_ticks_within(rt, n, Duration::from_secs(30));
}

/// Waits until the runtime has run `n` ticks; fails after `limit`.
fn wait_for_ticks_within(rt: &Runtime, n: u64, limit: Duration) {
    let start = std::time::Instant::now();
    while rt.stats().ticks < n {
        assert!(
            start.elapsed() < limit,
            "the runtime stalled: {} ticks",
            rt.stats().ticks
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn vm(period_us: i64) -> Vm {
    vm_of(SRC, period_us, lenient())
}

#[test]
fn an_input_from_another_thread_takes_effect_on_the_next_tick() {
    let rt = Runtime::spawn(vm(20_000)).expect("starts");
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
    std::thread::spawn(move || {
        inputs
            .send(Input::Sensor(rpl::SensorId(0), Value::Int(1)))
            .expect("sent")
    })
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
    let vm = rt.shutdown().vm;
    assert_eq!(
        vm.expect("the VM comes back")
            .sensor_value(rpl::SensorId(0)),
        Some(&Value::Int(1))
    );
}

#[test]
fn shutdown_loses_nothing_the_host_sent() {
    let rt = Runtime::spawn(vm(5_000)).expect("starts");
    let m = rpl::compile(SRC, "rt.rpl").expect("compiles").module;
    let ping = m.event("Ping").expect("Ping");
    let inputs = rt.inputs();
    for n in 0..200 {
        inputs
            .send(Input::Event(ping, vec![Value::Int(n)]))
            .expect("room");
    }
    // Host misuse is reported, not fatal, and does not take the rest down.
    inputs
        .send(Input::Event(ping, vec![Value::from("not an int")]))
        .expect("room");
    inputs
        .send(Input::Sensor(rpl::SensorId(99), Value::Int(1)))
        .expect("room");
    let done = rt.shutdown();
    assert!(done.vm.is_some());
    let stats = done.stats;
    let mut pings = Vec::new();
    let mut refused = 0;
    for out in done.unread {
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

#[test]
fn the_period_comes_from_the_config_and_must_be_sane() {
    let rt = Runtime::spawn(vm(2_000)).expect("starts");
    let mut outs = Vec::new();
    for _ in 0..3 {
        outs.push(
            rt.outputs()
                .recv_timeout(Duration::from_secs(5))
                .expect("tick"),
        );
    }
    let done = rt.shutdown();
    // Virtual time is the VM's: tick k is at k × 2 ms.
    let v = done.vm.expect("vm");
    assert!(v.tick_number() >= 3);
    assert_eq!(v.config().period_us, 2_000);
    match Runtime::spawn(vm_of(SRC, rpl::runtime::MAX_PERIOD_US + 1, lenient())) {
        Err(RuntimeError::Period { period_us }) => {
            assert_eq!(period_us, rpl::runtime::MAX_PERIOD_US + 1)
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("a period over an hour started"),
    }
    let e = Runtime::builder(vm(1_000))
        .input_capacity(0)
        .spawn()
        .err()
        .expect("refused");
    assert_eq!(e, RuntimeError::Capacity { queue: "input" });
    assert!(e.to_string().contains("input queue"));
}

#[test]
fn initial_inputs_are_seen_by_tick_zero() {
    let src = "sensor battery: float; @Low [battery] { when battery < 0.2 { fire(); } }";
    let lows = |initial: bool| {
        let mut b = Runtime::builder(vm_of(src, 1_000, lenient()));
        if initial {
            b = b.initial(Input::Sensor(rpl::SensorId(0), Value::Float(0.9)));
        }
        let rt = b.spawn().expect("starts");
        let first = rt
            .outputs()
            .recv_timeout(Duration::from_secs(5))
            .expect("tick 0");
        let m = rt.shutdown();
        assert!(m.vm.is_some());
        assert_eq!(first.tick, 0);
        first
            .records
            .iter()
            .filter(|r| matches!(r.body, rpl::trace::Body::Event { .. }))
            .count()
    };
    assert_eq!(
        lows(false),
        1,
        "a battery of 0.0 before the host says otherwise"
    );
    assert_eq!(lows(true), 0, "the robot's real first value");
}

#[test]
fn a_full_input_queue_refuses_and_hands_the_input_back() {
    // One tick a second: the queue does not drain during the test.
    let rt = Runtime::builder(vm(1_000_000))
        .input_capacity(4)
        .spawn()
        .expect("starts");
    // Let tick 0 pass so the queue is not drained under us.
    rt.outputs()
        .recv_timeout(Duration::from_secs(5))
        .expect("tick 0");
    let inputs = rt.inputs();
    for n in 0..4 {
        inputs
            .send(Input::Sensor(rpl::SensorId(0), Value::Int(n % 2)))
            .expect("room");
    }
    match inputs.send(Input::Sensor(rpl::SensorId(0), Value::Int(7))) {
        Err(SendError::Full(i)) => assert_eq!(i, Input::Sensor(rpl::SensorId(0), Value::Int(7))),
        r => panic!("{r:?}"),
    }
    assert_eq!(rt.stats().inputs_refused, 1);
    let done = rt.shutdown();
    // The four accepted ones were applied in the last tick.
    assert_eq!(
        done.vm.expect("vm").sensor_value(rpl::SensorId(0)),
        Some(&Value::Int(1))
    );
    match inputs.send(Input::Sensor(rpl::SensorId(0), Value::Int(0))) {
        Err(SendError::Stopped(_)) => {}
        r => panic!("{r:?}"),
    }
}

#[test]
fn every_input_accepted_during_shutdown_is_applied() {
    let src = "@Ping (n: int); var got: int = 0; #@Ping(n) { got += 1; }";
    let rt = Runtime::builder(vm_of(src, 500, lenient()))
        .input_capacity(2_000)
        .spawn()
        .expect("starts");
    let inputs = rt.inputs();
    let sender = std::thread::spawn(move || {
        let (mut ok, mut refused) = (0u64, 0u64);
        loop {
            match inputs.send(Input::Event(rpl::EventId(1), vec![Value::Int(1)])) {
                Ok(()) => ok += 1,
                Err(SendError::Full(_)) => {
                    refused += 1;
                    std::thread::yield_now();
                }
                Err(SendError::Stopped(_)) => return (ok, refused),
            }
        }
    });
    // Let the flood run for some ticks (by the tick count, not the clock,
    // so a loaded machine only makes it take longer).
    wait_for_ticks(&rt, 20);
    let done = rt.shutdown();
    let (ok, _) = sender.join().expect("sender");
    let v = done.vm.expect("vm");
    assert!(ok > 0);
    // `got` counts the dispatches: one per accepted input, none lost. Each
    // occurrence while the rule runs is its own activation (handlers end
    // within their tick), so every one counts.
    assert_eq!(
        v.global(rpl::GlobalId(0)),
        Some(&Value::Int(ok as i64)),
        "{ok} accepted"
    );
}

#[test]
fn unread_outputs_are_merged_not_lost_and_keep_their_actions() {
    // A behaviour that makes an async call every tick; the host reads
    // nothing while 30 ticks pass through a queue of 2.
    let src = "extern async fn go() -> int; @T every 1ms;
        $B { let x = go(); } #@T { join $B; }";
    let mut l = Linker::new();
    l.async_func("go", &[], rpl::Type::Int);
    let rt = Runtime::builder(vm_of(src, 1_000, l))
        .output_capacity(2)
        .spawn()
        .expect("starts");
    wait_for_ticks(&rt, 30);
    let done = rt.shutdown();
    let s = done.stats;
    assert!(s.records_dropped > 0 && s.outputs_merged > 0, "{s:?}");
    // One call was made (the behaviour waits for its completion), and it
    // reaches the host through the merged outputs.
    let calls: usize = done.unread.iter().map(|o| o.async_calls.len()).sum();
    assert_eq!(calls, 1);
    let merged: u64 = done.unread.iter().map(|o| o.merged_ticks).sum();
    assert!(merged > 0);
    let dropped: u64 = done.unread.iter().map(|o| o.dropped_records).sum();
    assert_eq!(
        dropped, s.records_dropped,
        "every dropped record is reported"
    );
}

#[test]
fn a_monitor_queries_live_state_while_the_runtime_owns_the_vm() {
    let rt = Runtime::builder(vm(1_000))
        .initial(Input::Sensor(rpl::SensorId(0), Value::Int(1)))
        .spawn()
        .expect("starts");
    let snap = rt.query(Duration::from_secs(5)).expect("answers");
    assert_eq!(snap.behaviours.len(), 1);
    assert_eq!(snap.behaviours[0].0, "React");
    assert_eq!(
        snap.behaviours[0].1,
        rpl::State::Finished,
        "joined at tick 0"
    );
    let done = rt.shutdown();
    assert!(done.vm.is_some());
}

#[test]
fn a_start_hook_that_fails_stops_the_start() {
    let e = Runtime::builder(vm(1_000))
        .on_thread_start(|| Err("SCHED_FIFO not permitted".into()))
        .spawn()
        .err()
        .expect("refused");
    assert_eq!(e, RuntimeError::Start("SCHED_FIFO not permitted".into()));
    let rt = Runtime::builder(vm(1_000))
        .on_thread_start(|| Ok(()))
        .spawn()
        .expect("starts");
    assert!(rt.shutdown().vm.is_some());
}

#[test]
fn a_host_function_that_panics_does_not_stop_the_runtime() {
    let src = "extern fn boom(); @T every 1ms; $B { boom(); } #@T { join $B; }";
    let mut l = Linker::new();
    l.func("boom", &[], rpl::Type::Unit, |_| panic!("driver bug"));
    let rt = Runtime::spawn(vm_of(src, 1_000, l)).expect("starts");
    let mut faults = 0;
    for _ in 0..5 {
        let o = rt
            .outputs()
            .recv_timeout(Duration::from_secs(5))
            .expect("ticking");
        faults += o
            .records
            .iter()
            .filter(|r| matches!(r.body, rpl::trace::Body::Fault { .. }))
            .count();
    }
    assert!(faults >= 1);
    let done = rt.shutdown();
    assert!(done.vm.is_some(), "the VM lives on");
}

/// A host that sends as fast as it can must not keep a tick from starting:
/// each tick takes what was queued when it began, the rest waits for the
/// next one. (The tick used to drain until the queue was empty, which a
/// fast sender never let happen.)
#[test]
fn a_host_that_keeps_sending_does_not_hold_the_tick_back() {
    let src = "sensor level: int; var x: int = 0;";
    let rt = Runtime::builder(vm_of(src, 500, lenient()))
        .input_capacity(1 << 20)
        .spawn()
        .expect("starts");
    let inputs = rt.inputs();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let sent_so_far = std::sync::Arc::new(std::sync::atomic::AtomicI64::new(0));
    let counter = sent_so_far.clone();
    let sender = std::thread::spawn(move || {
        let mut n = 0i64;
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            if inputs
                .send(Input::Sensor(rpl::SensorId(0), Value::Int(n)))
                .is_ok()
            {
                n += 1;
                counter.store(n, std::sync::atomic::Ordering::Relaxed);
            }
        }
        n
    });
    // The flood has begun (on a loaded machine the sender may start late)…
    let start = std::time::Instant::now();
    while sent_so_far.load(std::sync::atomic::Ordering::Relaxed) == 0 {
        assert!(start.elapsed() < Duration::from_secs(15), "nothing sent");
        std::thread::sleep(Duration::from_millis(1));
    }
    // …and 8 ticks of 0.5 ms go by under it: about 2 s here in a debug
    // build, the time to check and apply the flood; draining until empty
    // took 25 s.
    let ticks = rt.stats().ticks;
    wait_for_ticks_within(&rt, ticks + 8, Duration::from_secs(15));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let sent = sender.join().expect("sender");
    let done = rt.shutdown();
    assert!(sent > 0);
    // The last value sent was applied by the last tick.
    assert_eq!(
        done.vm.expect("vm").sensor_value(rpl::SensorId(0)),
        Some(&Value::Int(sent - 1))
    );
}
