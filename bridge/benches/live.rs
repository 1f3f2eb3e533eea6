//! The live bridge on loopback: sensor message → the action message it
//! causes, p50/p99 over N messages, beside zenoh's own publisher →
//! subscriber → publisher → subscriber round trip through an echo session
//! (the floor: the same two hops without RPL), measured in the same run;
//! and the Runtime's tick lateness at 1 ms and 10 ms with messages
//! flowing. `cargo bench -p rpl-bridge --bench live [-- N]`.

use rpl::runtime::Runtime;
use rpl_bridge::binding::Binding;
use rpl_bridge::iface::Store;
use rpl_bridge::live::Bridge;
use rpl_bridge::plan::Plan;
use rpl_bridge::{cdr, keys};
use rpl_bytecode::{Type, Value};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Publishes each new reading of `x` back through `act`.
const PROGRAM: &str = include_str!("echo.rpl");

/// `std_msgs/msg/Int64`'s `data`, from the built-in definitions.
fn int64() -> Plan {
    let m = Store::new(Vec::new())
        .message("std_msgs/msg/Int64")
        .unwrap();
    Plan::new(&m, &[("data", Type::Int)], &[]).unwrap()
}

/// Messages are sent this far apart (plus a phase, below).
const SPACING: Duration = Duration::from_millis(2);

fn session(listen: Option<u16>, connect: Option<u16>) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let ep = |p: Option<u16>| p.map_or("[]".to_owned(), |p| format!("[\"tcp/127.0.0.1:{p}\"]"));
    c.insert_json5("listen/endpoints", &ep(listen)).unwrap();
    c.insert_json5("connect/endpoints", &ep(connect)).unwrap();
    zenoh::open(c).wait().unwrap()
}

fn port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn ros_session() -> rpl_bridge::binding::Session {
    rpl_bridge::binding::Session::default()
}

/// Sends `n` values on `x_key` from `plant` and returns the latency of
/// each that came back on `act_key` (ns), in order.
fn drive(plant: &zenoh::Session, x_key: &str, act_key: &str, n: usize) -> Vec<u64> {
    let sent: Arc<Mutex<Vec<Option<Instant>>>> = Arc::new(Mutex::new(vec![None; n]));
    let lat: Arc<Mutex<Vec<u64>>> = Arc::default();
    let (s2, l2) = (sent.clone(), lat.clone());
    let p = Arc::new(int64());
    let p2 = p.clone();
    let _sub = plant
        .declare_subscriber(act_key.to_owned())
        .callback(move |s| {
            let now = Instant::now();
            if let Ok(v) = cdr::decode(&p2, &s.payload().to_bytes()) {
                if let [Value::Int(i)] = v.as_slice() {
                    if let Some(Some(t)) = s2.lock().unwrap().get(*i as usize) {
                        l2.lock().unwrap().push((now - *t).as_nanos() as u64);
                    }
                }
            }
        })
        .wait()
        .unwrap();
    let publisher = plant.declare_publisher(x_key.to_owned()).wait().unwrap();
    // Warm up until the path is matched end to end.
    let t = Instant::now();
    while lat.lock().unwrap().is_empty() && t.elapsed() < Duration::from_secs(10) {
        sent.lock().unwrap()[0] = Some(Instant::now());
        publisher
            .put(cdr::encode(&p, &[Value::Int(0)]).unwrap())
            .wait()
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    lat.lock().unwrap().clear();
    let start = Instant::now();
    for i in 1..n {
        // A pseudo-random phase in [0, 1 ms) against the tick, so that
        // the wait for the next tick is sampled, not locked to one phase.
        let phase = Duration::from_micros((i as u64).wrapping_mul(7919) % 1000);
        let due = start + SPACING * i as u32 + phase;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        sent.lock().unwrap()[i] = Some(Instant::now());
        publisher
            .put(cdr::encode(&p, &[Value::Int(i as i64)]).unwrap())
            .wait()
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(200));
    let v = lat.lock().unwrap().clone();
    v
}

fn pct(v: &mut [u64], p: f64) -> f64 {
    v.sort_unstable();
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
}

/// The RPL run at `period_us`: latencies and the Runtime's statistics.
fn rpl_run(period_us: i64, n: usize) -> (Vec<u64>, rpl::runtime::RuntimeStats) {
    let p = port();
    let plant = session(Some(p), None);
    let text = format!(
        "[session]\nconnect = [\"tcp/127.0.0.1:{p}\"]\n[sensors.x]\ntopic = \"/x\"\ntype = \"std_msgs/msg/Int64\"\n[externs.act]\ntopic = \"/act\"\ntype = \"std_msgs/msg/Int64\"\n"
    );
    let program = rpl::from_source(PROGRAM, "bench.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&text, "bench.bind.toml", &module).unwrap();
    let mut bridge = Bridge::open(&binding, &module).unwrap();
    let mut linker = rpl::Linker::new();
    bridge.link(&binding, &module, &mut linker);
    let config = rpl::Config {
        period_us,
        ..rpl::Config::default()
    };
    let vm = rpl::Vm::new(program, linker, config).unwrap();
    let rt = Runtime::builder(vm).spawn().unwrap();
    let inputs = rt.inputs();
    bridge
        .start(&binding, move |i| inputs.send(i).map_err(|e| e.to_string()))
        .unwrap();
    // Nobody reads outputs: the Runtime folds them (this run has no async calls).
    let s = ros_session();
    let lat = drive(
        &plant,
        &keys::topic_key(&s, "/x", Some(&int64().msg)),
        &keys::topic_key(&s, "/act", Some(&int64().msg)),
        n,
    );
    bridge.stop_receiving();
    let done = rt.shutdown();
    let stats = bridge.stats();
    assert_eq!(
        stats.inputs_dropped + stats.publish_dropped + stats.bad_messages,
        0,
        "{stats:?}"
    );
    drop(done.vm);
    bridge.close();
    (lat, done.stats)
}

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    // The floor: plant → echo → plant, the same keys and payloads.
    let p = port();
    let plant = session(Some(p), None);
    let echo = session(None, Some(p));
    let s = ros_session();
    let (x_key, act_key) = (
        keys::topic_key(&s, "/x", Some(&int64().msg)),
        keys::topic_key(&s, "/act", Some(&int64().msg)),
    );
    let back = echo.declare_publisher(act_key.clone()).wait().unwrap();
    let _echo = echo
        .declare_subscriber(x_key.clone())
        .callback(move |s| {
            let _ = back.put(s.payload().clone()).wait();
        })
        .wait()
        .unwrap();
    let mut floor = drive(&plant, &x_key, &act_key, n);
    drop(_echo);
    let _ = echo.close().wait();
    let _ = plant.close().wait();
    let (mut one, s1) = rpl_run(1000, n);
    let (mut ten, s10) = rpl_run(10_000, n / 2);
    println!(
        "messages: {n} at {} ms spacing, loopback",
        SPACING.as_millis()
    );
    println!("| path | received | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|");
    for (name, v) in [
        ("zenoh echo (floor)", &mut floor),
        ("RPL, 1 ms ticks", &mut one),
        ("RPL, 10 ms ticks", &mut ten),
    ] {
        let m = v.iter().max().copied().unwrap_or(0) as f64 / 1000.0;
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} |",
            v.len(),
            pct(v, 0.5),
            pct(v, 0.99),
            m
        );
    }
    println!("| period | ticks | lateness p50 µs | p99 µs | max µs | overruns |");
    println!("|---|---|---|---|---|---|");
    for (name, s) in [("1 ms", s1), ("10 ms", s10)] {
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {} |",
            s.ticks,
            us(s.lateness_p50),
            us(s.lateness_p99),
            us(s.lateness_max),
            s.overruns
        );
    }
}
