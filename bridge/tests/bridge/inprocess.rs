//! End to end in one process: a plant session and the bridge on rpl's
//! Runtime, two zenoh sessions on loopback (plain zenoh, JSON payloads,
//! multicast scouting off). A flood of events right before shutdown loses
//! nothing; a cancelled call tells the far side and its late reply is
//! dropped, counted.

use rpl_bridge::binding::Binding;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;

const PROGRAM: &str = "
sensor level: float;
extern fn act(v: float);
extern async fn slow(x: float) -> bool;
@Ping (n: int);
@Stop;
@High [level] { when level > 0.5 { fire(); } }
$Act { act(level); }
$Slow { let ok = slow(2.5); }
#@High { join $Act; join $Slow; }
#@Ping(n) { }
#@Stop { quit $Slow; }
";

use crate::common;
use common::{collect, fixture, plant, start, until};

#[test]
fn a_flood_before_shutdown_loses_nothing_and_cancels_tell_the_far_side() {
    let (plant, port) = plant();

    let binding_text = fixture("flood.bind.toml").replace("PORT", &port.to_string());
    let program = rpl::from_source(PROGRAM, "t.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&binding_text, "t.bind.toml", &module).unwrap();

    let acts: Arc<Mutex<Vec<String>>> = Arc::default();
    let a2 = acts.clone();
    let _acts = plant
        .declare_subscriber("t/act")
        .callback(move |s| {
            a2.lock()
                .unwrap()
                .push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned())
        })
        .wait()
        .unwrap();
    let (notices, _control) = collect(&plant, "t/slow/control");
    // The slow service answers only when told to, after the cancel.
    let pending: Arc<Mutex<Vec<zenoh::query::Query>>> = Arc::default();
    let p2 = pending.clone();
    let _slow = plant
        .declare_queryable("t/slow")
        .callback(move |q| p2.lock().unwrap().push(q))
        .wait()
        .unwrap();

    let (bridge, rt) = start(program, &binding, &module, 8192);

    let outputs = Arc::new(Mutex::new(Vec::new()));
    let (o2, rx) = (outputs.clone(), rt.outputs().clone());
    let stop_reader = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop_reader.clone();
    let bridge = Arc::new(bridge);
    let b2 = bridge.clone();
    let reader = std::thread::spawn(move || {
        while !s2.load(std::sync::atomic::Ordering::SeqCst) {
            if let Ok(o) = rx.recv_timeout(Duration::from_millis(10)) {
                b2.call(&o.async_calls);
                b2.notify("cancel", &o.cancelled);
                o2.lock().unwrap().push(o);
            }
        }
    });

    // The level rises: the robot acts once and starts the slow call.
    until(10, "the act publication", || {
        plant.put("t/level", "0.9").wait().unwrap();
        std::thread::sleep(Duration::from_millis(20));
        !acts.lock().unwrap().is_empty()
    });
    assert_eq!(acts.lock().unwrap()[0], "0.9");
    until(5, "the slow query", || !pending.lock().unwrap().is_empty());
    let q = pending.lock().unwrap().remove(0);
    assert_eq!(
        q.payload().map(|p| p.to_bytes().to_vec()),
        Some(b"2.5".to_vec())
    );
    // Stop quits $Slow: the far side hears of it, and its reply is late.
    plant.put("t/stop", "null").wait().unwrap();
    until(5, "the cancel notice", || {
        !notices.lock().unwrap().is_empty()
    });
    let n = notices.lock().unwrap()[0].clone();
    assert_eq!(
        (n["action"].as_str(), n["service"].as_str()),
        (Some("cancel"), Some("t/slow"))
    );
    q.reply("t/slow", "true").wait().unwrap();
    drop(q);
    until(5, "the late reply", || bridge.stats().late_replies == 1);

    // A flood of events, then shutdown: every one received is applied.
    const FLOOD: u64 = 3000;
    let before = bridge.stats().received;
    for i in 0..FLOOD {
        plant.put("t/ping", i.to_string()).wait().unwrap();
    }
    until(20, "the flood to arrive", || {
        bridge.stats().received >= before + FLOOD
    });
    bridge.stop_receiving();
    let done = rt.shutdown();
    stop_reader.store(true, std::sync::atomic::Ordering::SeqCst);
    reader.join().unwrap();
    let mut all = std::mem::take(&mut *outputs.lock().unwrap());
    all.extend(done.unread);
    let pings = all
        .iter()
        .flat_map(|o| &o.records)
        .filter(|r| matches!(&r.body, rpl::trace::Body::Event { event, .. } if module.events[*event as usize].name == "Ping"))
        .count() as u64;
    let dropped: u64 = all.iter().map(|o| o.dropped_records).sum();
    let stats = bridge.stats();
    assert_eq!(stats.inputs_dropped, 0, "{stats:?}");
    assert_eq!(stats.bad_messages, 0, "{stats:?}");
    assert_eq!(dropped, 0, "the reader kept up");
    assert_eq!(
        pings, FLOOD,
        "every ping the bridge received reached the VM"
    );
    assert_eq!(stats.calls, 1);
    assert_eq!(stats.published, 1);
}

/// Records through a live session: a `Pose2D` message becomes a record
/// sensor, and an extern that takes a record of two records publishes a
/// `Twist` (JSON messages on plain zenoh).
#[test]
fn records_ride_messages_both_ways() {
    let (plant, port) = plant();
    let binding_text = fixture("records.zenoh.bind.toml").replace("PORT", &port.to_string());
    let src = "
        type Pose = { x: float, y: float, theta: float };
        type V = { x: float, z: float };
        type Motion = { linear: V, angular: V };
        sensor pose: Pose;
        extern fn drive(m: Motion);
        @Far [pose] { when pose.x > 1.0 { fire(); } }
        $Back { drive(Motion { linear: V { x: -pose.x, z: 0.0 }, angular: V { x: 0.0, z: pose.theta } }); }
        #@Far { join $Back; }";
    let program = rpl::from_source(src, "r.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&binding_text, "r.bind.toml", &module).unwrap();
    let (sent, _cmd) = collect(&plant, "t/cmd_vel");
    let (bridge, rt) = start(program, &binding, &module, 4096);
    until(10, "the Twist", || {
        plant
            .put("t/pose", r#"{"x": 2.5, "y": 0.0, "theta": 0.75}"#)
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        !sent.lock().unwrap().is_empty()
    });
    let twist = sent.lock().unwrap()[0].clone();
    assert_eq!(twist["linear"]["x"], serde_json::json!(-2.5));
    assert_eq!(twist["linear"]["y"], serde_json::json!(0.0));
    assert_eq!(twist["angular"]["z"], serde_json::json!(0.75));
    bridge.stop_receiving();
    drop(rt.shutdown());
    assert_eq!(bridge.stats().bad_messages, 0, "{:?}", bridge.stats());
}
