//! The bridge as a ROS 2 endpoint (rmw_zenoh conventions) against a plant
//! session on loopback: each publisher and client has its own gid, the
//! XXH3-128 of its liveliness token, and its own sequence numbers from 1;
//! `control` notices are a real publisher with a token and attachments; a
//! service with no server fails as not available at once, unlike one that
//! does not answer in time; `wait_ms` waits for the server to appear; and
//! only calls still in flight are cancelled at shutdown.

use crate::common;
#[path = "../common/rmw_token.rs"]
mod rmw_token;
use common::{fixture, plant, start, until, Reader};
use rpl_bridge::binding::Binding;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

const PROGRAM: &str = r#"
sensor go: int;
extern fn a(v: int);
extern fn b(v: int);
extern async fn ask() -> bool;
extern async fn gone() -> bool;
extern async fn stuck() -> bool;
@Go [go] (n: int) { when go > 0 { fire(go); } }
$Pub { a(1); a(2); a(3); b(1); b(2); }
$Ask { if ask() { log("ask: true"); } }
$Gone { if gone() { log("gone: true"); } }
$Stuck { if stuck() { log("stuck: true"); } }
#@Go(n) { join $Pub; join $Ask; join $Gone; join $Stuck; }
"#;

/// (sequence number, gid) of an rmw_zenoh attachment.
type Attachment = (i64, [u8; 16]);

fn attachment(s: &zenoh::sample::Sample) -> Attachment {
    let (seq, _time, gid): (i64, i64, [u8; 16]) =
        zenoh_ext::z_deserialize(s.attachment().expect("an attachment")).expect("it decodes");
    (seq, gid)
}

/// Every (key, attachment) the plant receives under `key`.
type Seen = Arc<Mutex<Vec<(String, Attachment)>>>;
fn attachments(plant: &zenoh::Session, key: &str) -> (Seen, zenoh::pubsub::Subscriber<()>) {
    let got: Seen = Arc::default();
    let g = got.clone();
    let sub = plant
        .declare_subscriber(key)
        .callback(move |s| {
            g.lock()
                .unwrap()
                .push((s.key_expr().to_string(), attachment(&s)))
        })
        .wait()
        .unwrap();
    (got, sub)
}

/// The ROS 2 graph's liveliness tokens that `plant` sees now.
fn ros_tokens(plant: &zenoh::Session) -> Vec<String> {
    plant
        .liveliness()
        .get("@ros2_lv/**")
        .wait()
        .unwrap()
        .iter()
        .filter_map(|r| r.result().ok().map(|s| s.key_expr().to_string()))
        .collect()
}

#[test]
fn ros_endpoints_have_their_own_gids_sequences_and_errors() {
    let (plant, port) = plant();
    let text = fixture("ends.bind.toml").replace("PORT", &port.to_string());
    let program = rpl::from_source(PROGRAM, "ends.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&text, "ends.bind.toml", &module).unwrap();
    let (seen, _s1) = attachments(&plant, "0/a/**");
    let (seen_b, _s2) = attachments(&plant, "0/b/**");
    let (notices, _s3) = attachments(&plant, "0/calls/control/**");
    let rosout: Arc<Mutex<Vec<Vec<u8>>>> = Arc::default();
    let r2 = rosout.clone();
    let _s4 = plant
        .declare_subscriber("0/rosout/rcl_interfaces::msg::dds_::Log_/*")
        .callback(move |s| r2.lock().unwrap().push(s.payload().to_bytes().to_vec()))
        .wait()
        .unwrap();
    // /stuck takes the query and never answers; /ask appears later.
    let held: Arc<Mutex<Vec<zenoh::query::Query>>> = Arc::default();
    let h2 = held.clone();
    let stuck_key =
        rpl_bridge::keys::service_key(&binding.session, "/stuck", binding.calls[2].srv.as_deref());
    let _stuck = plant
        .declare_queryable(stuck_key)
        .callback(move |q| h2.lock().unwrap().push(q))
        .wait()
        .unwrap();

    let (bridge, rt) = start(program, &binding, &module, 1024);
    let bridge = Arc::new(bridge);
    let b2 = bridge.clone();
    let logs: Arc<Mutex<Vec<(Instant, String)>>> = Arc::default();
    let l2 = logs.clone();
    let m2 = module.clone();
    let reader = Reader::spawn(&rt, move |o| {
        b2.call(&o.async_calls);
        b2.notify("cancel", &o.cancelled);
        for r in &o.records {
            let j = r.to_json(&m2);
            if j.contains("\"fn\":\"log\"") || j.contains("\"kind\":\"fault\"") {
                l2.lock().unwrap().push((Instant::now(), j));
            }
        }
    });
    let go_key = rpl_bridge::keys::topic_key(
        &binding.session,
        "/go",
        binding.sensors[0].codec.message().map(|m| &**m),
    );
    // Once the subscription is up, one message starts everything.
    std::thread::sleep(Duration::from_millis(500));
    let t0 = Instant::now();
    plant
        .put(&go_key, [0u8, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0])
        .wait()
        .unwrap();
    until(10, "the five publications", || {
        seen.lock().unwrap().len() + seen_b.lock().unwrap().len() >= 5
    });

    // Each publisher numbers its own messages from 1.
    let a: Vec<_> = seen.lock().unwrap().iter().map(|x| x.1).collect();
    let b: Vec<_> = seen_b.lock().unwrap().iter().map(|x| x.1).collect();
    assert_eq!(a.iter().map(|x| x.0).collect::<Vec<_>>(), [1, 2, 3]);
    assert_eq!(b.iter().map(|x| x.0).collect::<Vec<_>>(), [1, 2]);
    assert!(a.iter().all(|x| x.1 == a[0].1) && b.iter().all(|x| x.1 == b[0].1));
    assert_ne!(a[0].1, b[0].1, "one gid per publisher");
    // ... the gid of its own liveliness token, as rmw_zenoh derives it.
    let tokens = ros_tokens(&plant);
    for t in &tokens {
        rmw_token::parse(t).unwrap_or_else(|e| panic!("rmw_zenoh refuses {t}: {e}"));
    }
    let gid_of = |needle: &str| {
        let t = tokens
            .iter()
            .find(|t| t.contains(needle))
            .unwrap_or_else(|| panic!("no token with {needle}: {tokens:#?}"));
        rpl_bridge::keys::gid(t)
    };
    assert_eq!(a[0].1, gid_of("/MP/%/%/ends/%a/"));
    assert_eq!(b[0].1, gid_of("/MP/%/%/ends/%b/"));
    // The control topic (shared by two calls) is one publisher of the graph.
    let control = tokens
        .iter()
        .filter(|t| t.contains("/MP/%/%/ends/%calls%control/std_msgs::msg::dds_::String_/"))
        .count();
    assert_eq!(control, 1, "{tokens:#?}");

    // The first log line that contains `needle`, once there is one.
    let first_log = |secs: u64, needle: &str| {
        let find = || {
            logs.lock()
                .unwrap()
                .iter()
                .find(|l| l.1.contains(needle))
                .cloned()
        };
        until(secs, needle, || find().is_some());
        find().unwrap()
    };
    // /gone has no server and no wait: it fails at once, as not available.
    let gone = first_log(5, "gone");
    assert!(
        gone.1.contains("is not available: no server answers it"),
        "{}",
        gone.1
    );
    assert!(
        gone.0 - t0 < Duration::from_secs(5),
        "long before its 20 s timeout"
    );
    // /stuck has a server that does not answer: no reply in time.
    let stuck = first_log(10, "stuck");
    assert!(
        stuck.1.contains("no reply from") && stuck.1.contains("within 600 ms"),
        "{}",
        stuck.1
    );

    // /ask waits for its server, which appears a while after the call.
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        !logs.lock().unwrap().iter().any(|l| l.1.contains("ask")),
        "the call waits"
    );
    let ask_key =
        rpl_bridge::keys::service_key(&binding.session, "/ask", binding.calls[0].srv.as_deref());
    let asked: Arc<Mutex<Vec<Attachment>>> = Arc::default();
    let a2 = asked.clone();
    let k2 = ask_key.clone();
    let _ask = plant
        .declare_queryable(ask_key)
        .callback(move |q| {
            let (seq, _t, gid): (i64, i64, [u8; 16]) =
                zenoh_ext::z_deserialize(q.attachment().unwrap()).unwrap();
            a2.lock().unwrap().push((seq, gid));
            // Trigger's response: success = true, message "ok".
            let reply = [0u8, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0];
            q.reply(k2.clone(), reply.to_vec()).wait().unwrap();
        })
        .wait()
        .unwrap();
    until(10, "/ask to answer", || {
        logs.lock()
            .unwrap()
            .iter()
            .any(|l| l.1.contains("\"ask: true\""))
    });
    let asked = asked.lock().unwrap().clone();
    assert_eq!(asked.len(), 1, "one query reached the server: {asked:?}");
    assert!(
        asked[0].0 >= 2,
        "queries before the server appeared were numbered too"
    );
    assert_eq!(asked[0].1, gid_of("/SC/%/%/ends/%ask/"));

    // `log` lines go to /rosout as rcl_interfaces/msg/Log, at INFO.
    assert!(tokens
        .iter()
        .any(|t| t.contains("/MP/%/%/ends/%rosout/rcl_interfaces::msg::dds_::Log_/RIHS01_")));
    bridge.rosout(1_700_000_000_250_000, "ends", "hello");
    until(5, "the /rosout line", || !rosout.lock().unwrap().is_empty());
    let log = rosout.lock().unwrap()[0].clone();
    let u32_at = |i: usize| u32::from_le_bytes(log[i..i + 4].try_into().unwrap());
    assert_eq!(
        (u32_at(4), u32_at(8)),
        (1_700_000_000, 250_000_000),
        "stamp"
    );
    assert_eq!(log[12], 20, "INFO");
    assert_eq!(u32_at(16), 5);
    assert_eq!(&log[20..25], b"ends\0");
    assert_eq!(u32_at(28), 6);
    assert_eq!(&log[32..38], b"hello\0");

    // Nothing is in flight now: shutdown cancels nothing.
    assert_eq!(bridge.in_flight(), Vec::<u64>::new());
    bridge.cancel_in_flight();
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        notices.lock().unwrap().is_empty(),
        "finished calls are not cancelled"
    );
    reader.stop(&bridge, rt);
    let stats = bridge.stats();
    assert_eq!(
        (stats.calls, stats.replies, stats.calls_failed),
        (3, 1, 2),
        "{stats:?}"
    );
}

/// A folder of interfaces with example_interfaces/action/Fibonacci, for
/// a binding's `interfaces`.
fn fibonacci_interfaces(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("rpl-{name}-{}", std::process::id()));
    std::fs::create_dir_all(d.join("example_interfaces/action")).unwrap();
    std::fs::write(
        d.join("example_interfaces/action/Fibonacci.action"),
        "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n",
    )
    .unwrap();
    d
}

/// Every kind of endpoint the bridge declares, in one binding: each of its
/// liveliness tokens passes rmw_zenoh's own parser (ported in
/// `common/rmw_token.rs`, with the commit it was read at), and carries the
/// QoS the binding asked for.
#[test]
fn every_token_rpl_emits_passes_rmw_zenohs_parser() {
    let (plant, port) = plant();
    let d = fibonacci_interfaces("tokens");
    let src = r#"
sensor level: float;
extern fn say(v: float);
extern fn latch(v: float);
extern async fn ask() -> bool;
extern async fn fib(order: int) -> bool;
extern fn arm_reply(id: int, ok: bool, message: string);
extern fn fb(id: int, seq: [int; 8]);
extern fn done(id: int, ok: bool, seq: [int; 8]);
@Go (v: float);
@Arm(id: int, on_: bool);
@Fib(id: int, order: int);
"#;
    let text = fixture("every.bind.toml")
        .replace("DIR", &d.to_string_lossy())
        .replace("PORT", &port.to_string());
    let program = rpl::from_source(src, "every.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&text, "every.bind.toml", &module).unwrap();
    // Multicast scouting is off in the session the bridge opens, and
    // nothing listens beyond loopback.
    let config = rpl_bridge::live::zenoh_config(&binding).unwrap();
    assert_eq!(
        config.get_json("scouting/multicast/enabled").unwrap(),
        "false"
    );
    assert_eq!(
        config.get_json("listen/endpoints").unwrap(),
        r#"["tcp/127.0.0.1:0"]"#
    );
    let mut bridge = rpl_bridge::live::Bridge::open(&binding, &module).unwrap();
    bridge.follow_clock(&binding, |_| true).unwrap();
    bridge.start(&binding, |_| Ok(())).unwrap();
    let mut tokens: Vec<String> = Vec::new();
    until(10, "every token", || {
        tokens = ros_tokens(&plant);
        // node; MP say, latched, control, rosout, 2 served feedback/status;
        // MS level, go, clock, 2 client feedback/status; SC ask, 3 action
        // client services; SS arm, 3 action server services.
        tokens.len() >= 20
    });
    let parsed: Vec<rmw_token::Entity> = tokens
        .iter()
        .map(|t| rmw_token::parse(t).unwrap_or_else(|e| panic!("rmw_zenoh refuses {t}: {e}")))
        .collect();
    let count = |k: &str| parsed.iter().filter(|e| e.kind == k).count();
    assert_eq!(
        (
            count("NN"),
            count("MP"),
            count("MS"),
            count("SC"),
            count("SS")
        ),
        (1, 6, 5, 4, 4),
        "{tokens:#?}"
    );
    assert!(parsed
        .iter()
        .all(|e| e.namespace == "/r1" && e.node == "every"));
    let topic = |name: &str| {
        parsed
            .iter()
            .find(|e| e.topic.as_ref().is_some_and(|t| t.0 == name))
            .unwrap_or_else(|| panic!("no token for {name}: {tokens:#?}"))
    };
    // (reliability, durability, history, depth) as rmw_zenoh reads them.
    assert_eq!(topic("/r1/level").qos, Some((2, 2, 1, 5)), "sensor_data");
    assert_eq!(
        topic("/r1/latched").qos,
        Some((1, 1, 2, 42)),
        "transient local, keep all"
    );
    assert_eq!(topic("/go").qos, Some((1, 2, 1, 10)), "the default profile");
    assert_eq!(topic("/rosout").qos, Some((1, 1, 1, 1000)));
    assert_eq!(
        topic("/r1/fibonacci/_action/status").qos,
        Some((1, 1, 1, 1))
    );
    assert_eq!(
        topic("/r1/fibonacci/_action/send_goal")
            .topic
            .as_ref()
            .unwrap()
            .1,
        "example_interfaces::action::dds_::Fibonacci_SendGoal_"
    );
    bridge.close();
    let _ = std::fs::remove_dir_all(&d);
}

/// A service the program serves, in-process: a query with rmw_zenoh's
/// attachment becomes `@Arm(id, …)`, the reply extern's answer comes back
/// with the request's sequence number and the client's gid, and a request
/// the program does not answer in time gets an error reply.
#[test]
fn a_served_service_answers_with_the_clients_identity() {
    let (plant, port) = plant();
    let text = fixture("srv.bind.toml").replace("PORT", &port.to_string());
    let src = r#"
@Arm(id: int, on_: bool);
extern fn arm_reply(id: int, ok: bool, message: string);
$A(id: int, on_: bool) { if on_ { arm_reply(id, true, "ok"); } }
#@Arm(id, on_) { join $A(id, on_); }
"#;
    let program = rpl::from_source(src, "srv.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&text, "srv.bind.toml", &module).unwrap();
    let (bridge, rt) = start(program, &binding, &module, 64);
    let bridge = Arc::new(bridge);
    let b2 = bridge.clone();
    // The output reader, as the CLI's: it also expires served requests.
    let reader = Reader::spawn(&rt, move |o| {
        b2.call(&o.async_calls);
    });
    let key =
        rpl_bridge::keys::service_key(&binding.session, "/arm", binding.serves[0].srv.as_deref());
    std::thread::sleep(Duration::from_millis(300));
    let gid: [u8; 16] = std::array::from_fn(|i| i as u8 + 1);
    let ask = |seq: i64, on: u8| {
        let att = zenoh_ext::z_serialize(&(seq, 0i64, gid));
        plant
            .get(key.clone())
            .payload(vec![0u8, 1, 0, 0, on])
            .attachment(att)
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap()
            .recv()
            .unwrap()
    };
    let r = ask(7, 1);
    let sample = r.result().expect("an answer");
    // SetBool's response: success, then the message "ok".
    assert_eq!(
        &sample.payload().to_bytes()[..],
        [0, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0]
    );
    let (seq, _t, g): (i64, i64, [u8; 16]) =
        zenoh_ext::z_deserialize(sample.attachment().unwrap()).unwrap();
    assert_eq!((seq, g), (7, gid), "the request's identity echoed");
    let r = ask(8, 0);
    let e = r.result().expect_err("no answer: an error reply");
    assert!(
        e.payload()
            .try_to_string()
            .unwrap()
            .contains("was not answered within 300 ms"),
        "{:?}",
        e.payload().try_to_string()
    );
    reader.stop(&bridge, rt);
    let s = bridge.stats();
    assert_eq!(
        (s.requests, s.answered, s.requests_failed),
        (2, 1, 1),
        "{s:?}"
    );
}

/// A goal the action's request cannot carry (an `order` past int32) fails
/// its call at once, with the reason, and the behaviour faults saying so:
/// the bridge forgets the goal and sends nothing.
#[test]
fn a_goal_that_does_not_encode_fails_its_call_with_the_reason() {
    let (plant, port) = plant();
    let d = fibonacci_interfaces("goal");
    let src = r#"
extern async fn fib(order: int) -> bool;
@T every 10ms;
$B { let ok = fib(10000000000); log("never"); }
#@T { join $B; }
"#;
    let text = fixture("goal.bind.toml")
        .replace("DIR", &d.to_string_lossy())
        .replace("PORT", &port.to_string());
    let program = rpl::from_source(src, "goal.rpl").unwrap();
    let module = program.module().clone();
    let binding = Binding::parse(&text, "goal.bind.toml", &module).unwrap();
    let (sent, _goals) = {
        let seen: Arc<Mutex<usize>> = Arc::default();
        let s2 = seen.clone();
        let q = plant
            .declare_queryable("**/fibonacci/_action/send_goal/**")
            .callback(move |_| *s2.lock().unwrap() += 1)
            .wait()
            .unwrap();
        (seen, q)
    };
    let (bridge, rt) = start(program, &binding, &module, 1024);
    let bridge = Arc::new(bridge);
    let b2 = bridge.clone();
    let faults: Arc<Mutex<Vec<String>>> = Arc::default();
    let f2 = faults.clone();
    let m2 = module.clone();
    let reader = Reader::spawn(&rt, move |o| {
        b2.call(&o.async_calls);
        for r in &o.records {
            let j = r.to_json(&m2);
            if j.contains("\"kind\":\"fault\"") || j.contains("never") {
                f2.lock().unwrap().push(j);
            }
        }
    });
    until(10, "the call's fault", || {
        !faults.lock().unwrap().is_empty()
    });
    reader.stop(&bridge, rt);
    let faults = faults.lock().unwrap();
    assert!(
        faults[0].contains("the goal for `fibonacci` does not encode")
            && faults[0].contains("does not fit int32"),
        "{faults:?}"
    );
    assert!(!faults.iter().any(|f| f.contains("never")), "{faults:?}");
    assert_eq!(*sent.lock().unwrap(), 0, "no goal went out");
    let stats = bridge.stats();
    assert!(stats.calls_failed >= 1, "{stats:?}");
    let _ = std::fs::remove_dir_all(&d);
}
