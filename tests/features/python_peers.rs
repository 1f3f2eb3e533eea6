//! Interop with independent implementations, in Python: eclipse-zenoh for
//! the session, rosbags for type hashes and CDR, pycdr2 for CDR, and the
//! `mcap` package for bags. `.ci/run` installs them with pip and sets
//! `RPL_REQUIRE_PY_PEERS=1`, so there a missing module fails the test;
//! elsewhere the tests skip, saying why.

use crate::fib;
use crate::process::{
    assert_goals_traced, assert_replays, free_port, interrupt, live_run, output_within, root,
    write_live, Peer, Reap,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `python3`, if it has the peers' modules.
fn python() -> Option<Command> {
    let ok = Command::new("python3")
        .args(["-c", "import zenoh, pycdr2, rosbags, mcap"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        return Some(Command::new("python3"));
    }
    assert!(
        std::env::var_os("RPL_REQUIRE_PY_PEERS").is_none(),
        "RPL_REQUIRE_PY_PEERS is set but python3 lacks eclipse-zenoh, pycdr2, rosbags or mcap"
    );
    eprintln!("skipped: python3 lacks eclipse-zenoh, pycdr2, rosbags or mcap (pip install eclipse-zenoh pycdr2 rosbags mcap)");
    None
}

fn dir(name: &str) -> PathBuf {
    crate::process::dir("py", name)
}

#[test]
fn a_python_ros2_peer_talks_to_a_live_run() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let port = free_port();
    let mut peer = Peer::start("ros2_peer.py", &[&port.to_string()]);
    let d = dir("peer");
    let bind = d.join("patrol.bind.toml");
    let text = std::fs::read_to_string(root().join("examples/ros2/patrol.bind.toml")).unwrap();
    std::fs::write(&bind, text.replace("7447", &port.to_string())).unwrap();
    let mut rpl = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args(["run", "examples/ros2/patrol.rpl", "--for", "120s", "--live"])
        .arg(&bind)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let report = peer.report();
    interrupt(&mut rpl);
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut rpl.stdout.take().unwrap(), &mut stdout).unwrap();
    let j: serde_json::Value = serde_json::from_str(&report).unwrap();
    // RPL called the Python /dock service on the key with ROS 2's own
    // Trigger hash, with an rmw attachment, and took its answer.
    let dock = j["dock"].as_array().unwrap();
    assert_eq!(dock.len(), 1, "{report}");
    assert_eq!(dock[0]["attachment_len"], 33, "seq, time, gid: {report}");
    assert!(stdout.contains("docked: true"), "{stdout}");
    // pycdr2 decoded what RPL published, on the key rosbags' hash names.
    assert_eq!(j["cmd_vel"], serde_json::json!([0.3, 0.0]), "{report}");
    // The type hashes rosbags computes are the bridge's.
    let mut store = rpl_bridge::iface::Store::new(Vec::new());
    for (name, h) in j["hashes"].as_object().unwrap() {
        let m = store.message(name).unwrap();
        assert_eq!(
            h,
            &serde_json::json!(rpl_bridge::rihs::message_hash(&m)),
            "{name}"
        );
    }
    assert_eq!(j["hashes"].as_object().unwrap().len(), 7);
    let tokens: Vec<&str> = j["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|t| t.as_str())
        .collect();
    assert!(
        tokens.iter().any(|t| t.ends_with("/NN/%/%/patrol")),
        "{tokens:?}"
    );
    assert!(
        tokens
            .iter()
            .any(|t| t.contains("/MP/%/%/patrol/%cmd_vel/")),
        "{tokens:?}"
    );
}

#[test]
fn a_bag_written_by_python_drives_a_run_and_its_mcap_trace_reads_back() {
    let _turn = crate::turn_read();
    let Some(mut py) = python() else { return };
    let d = dir("bag");
    let (bag, out) = (d.join("patrol.mcap"), d.join("trace.mcap"));
    let st = py
        .arg(root().join("tests/py/bag.py"))
        .arg("write")
        .arg(&bag)
        .status()
        .unwrap();
    assert!(st.success());
    let scenario = d.join("patrol.toml");
    std::fs::write(
        &scenario,
        "[externs.dock]\ntakes = \"2s\"\nreturns = true\n",
    )
    .unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args([
            "run",
            "examples/ros2/patrol.rpl",
            "--color",
            "never",
            "--bag",
        ])
        .arg(&bag)
        .args(["--bind", "examples/ros2/patrol.bind.toml", "--scenario"])
        .arg(&scenario)
        .arg("--trace-mcap")
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr),
    );
    assert!(run.status.success(), "{stderr}");
    // The bag's clock: it starts at 22:13:20 UTC; the goal is at +0.5 s,
    // the bump at +3 s, the low battery at +6 s.
    assert!(stdout.contains("22:13:20.500  @Go(0.4)"), "{stdout}");
    assert!(stdout.contains("22:13:23.000  @Bumped"), "{stdout}");
    assert!(
        stdout.contains("22:13:26.000  @BatteryLow(0.15)"),
        "{stdout}"
    );
    assert!(stdout.contains("log: docked: true"), "{stdout}");
    assert!(
        stderr.contains("not bound, skipped: `/tf_static` (1 messages)"),
        "{stderr}"
    );

    let read = Command::new("python3")
        .arg(root().join("tests/py/bag.py"))
        .arg("read")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let event = &j["schemas"]["rpl.trace.event"];
    assert_eq!(event[0], "jsonschema");
    assert_eq!(event[1]["properties"]["event"]["type"], "string");
    let msgs = j["messages"].as_array().unwrap();
    let events: Vec<(&str, u64)> = msgs
        .iter()
        .filter(|m| m[0] == "/rpl/event")
        .map(|m| (m[3]["event"].as_str().unwrap(), m[2].as_u64().unwrap()))
        .collect();
    const T0: u64 = 1_700_000_000_000_000_000;
    assert_eq!(
        events,
        [
            ("Go", T0 + 500_000_000),
            ("Bumped", T0 + 3_000_000_000),
            ("BatteryLow", T0 + 6_000_000_000)
        ]
    );
    assert!(msgs.iter().all(|m| m[1] == "json"));
    assert!(msgs
        .iter()
        .any(|m| m[0] == "/rpl/state" && m[3]["behaviour"] == "Charge"));
}

/// The message definitions of rosbags' Jazzy type store, written as
/// `.msg` files into `<dir>/share` by `tests/py/interfaces.py`, and the
/// hashes rosbags computes for them.
fn jazzy_interfaces(py: &mut Command, d: &Path) -> serde_json::Map<String, serde_json::Value> {
    let out = py
        .arg(root().join("tests/py/interfaces.py"))
        .arg(d.join("share"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    match serde_json::from_slice(&out.stdout).expect("a JSON object") {
        serde_json::Value::Object(m) => m,
        other => panic!("not an object: {other}"),
    }
}

fn holds_char(m: &rpl_bridge::iface::MsgType) -> bool {
    use rpl_bridge::iface::{Base, Prim};
    m.fields.iter().any(|f| match &f.ty.base {
        Base::Prim(p) => *p == Prim::Char,
        Base::Msg(n) => holds_char(n),
        Base::String { .. } => false,
    })
}

/// Every message type of rosbags' Jazzy store parses from its definition
/// and gets the hash rosbags computes, but for the types holding `char`:
/// rosbags hashes `char` as FieldType 13 (CHAR), ROS 2 as 3 (UINT8, since
/// rosidl turns a .msg `char` into IDL `uint8`), which the Trigger and
/// SetBool hashes ROS 2 publishes confirm (`bridge/src/rihs.rs`, through
/// `ServiceEventInfo.client_gid`). There the bridge follows ROS 2.
#[test]
fn every_jazzy_message_hashes_as_rosbags_computes() {
    let _turn = crate::turn_read();
    let Some(mut py) = python() else { return };
    let d = dir("jazzy");
    let hashes = jazzy_interfaces(&mut py, &d);
    assert!(hashes.len() > 150, "{} types", hashes.len());
    let mut store = rpl_bridge::iface::Store::new(vec![d.join("share")]);
    let mut char_types = Vec::new();
    for (name, h) in &hashes {
        let m = store
            .message(name)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            !m.file.starts_with("<builtin>"),
            "{name} was read from the folder"
        );
        let ours = rpl_bridge::rihs::message_hash(&m);
        if holds_char(&m) {
            assert_ne!(h, ours, "{name}: rosbags hashes char as CHAR");
            char_types.push(name.as_str());
        } else {
            assert_eq!(h, ours, "{name}");
        }
    }
    assert!(char_types.contains(&"service_msgs/msg/ServiceEventInfo"));
    assert!(char_types.len() <= 8, "{char_types:?}");
    // The bridge's own built-in definitions hash as rosbags' do.
    let mut builtins = rpl_bridge::iface::Store::new(Vec::new());
    let mut checked = 0;
    for name in rpl_bridge::iface::builtin::names().filter(|n| n.contains("/msg/")) {
        let m = builtins.message(name).unwrap();
        assert!(m.file.starts_with("<builtin>"), "{name}");
        if let Some(h) = hashes.get(name).filter(|_| !holds_char(&m)) {
            assert_eq!(h, rpl_bridge::rihs::message_hash(&m), "built-in {name}");
            checked += 1;
        }
    }
    assert!(checked >= 15, "{checked} built-ins checked");
}

/// A Python robot (rosbags' CDR and hashes) publishes BatteryState and
/// Odometry, each with its Header; RPL reads them into records through
/// definitions found under AMENT_PREFIX_PATH and answers on /cmd_vel with
/// a Twist built from a record, which rosbags decodes.
#[test]
fn battery_state_and_odometry_in_twist_out() {
    let _turn = crate::turn_read();
    let Some(mut py) = python() else { return };
    let d = dir("robot");
    jazzy_interfaces(&mut py, &d);
    let port = free_port();
    let mut peer = Peer::start("robot_peer.py", &[&port.to_string()]);
    let bind = d.join("battery.bind.toml");
    let text = std::fs::read_to_string(root().join("examples/ros2/battery.bind.toml")).unwrap();
    std::fs::write(&bind, text.replace("7447", &port.to_string())).unwrap();
    let mut rpl = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args([
            "run",
            "examples/ros2/battery.rpl",
            "--quiet",
            "--for",
            "60s",
            "--live",
        ])
        .arg(&bind)
        .env("AMENT_PREFIX_PATH", &d)
        .current_dir(root())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let report = match peer.lines.next() {
        Some(Ok(r)) => r,
        _ => {
            let _ = rpl.kill();
            let mut err = String::new();
            std::io::Read::read_to_string(&mut rpl.stderr.take().unwrap(), &mut err).unwrap();
            panic!("the peer did not report; rpl said:\n{err}");
        }
    };
    interrupt(&mut rpl);
    let mut err = String::new();
    std::io::Read::read_to_string(&mut rpl.stderr.take().unwrap(), &mut err).unwrap();
    let j: serde_json::Value = serde_json::from_str(&report).unwrap();
    let twists = j["twists"].as_array().unwrap();
    // BatteryState: percentage 0.125, 3 cells, stamped 12.5 s.
    assert!(
        twists.contains(&serde_json::json!([0.125, 3.0, 12.5])),
        "{report}\n{err}"
    );
    // Odometry: position.x 2.0, 36 covariance entries, stamped 7.25 s.
    assert!(
        twists.contains(&serde_json::json!([2.0, 36.0, 7.25])),
        "{report}\n{err}"
    );
}

/// Transient local both ways, against zenoh-ext's advanced publisher and
/// subscriber in Python (as rmw_zenoh builds them): a `/robot_description`
/// published before RPL started reaches its sensor, and what RPL published
/// latched reaches a subscriber that joins after it was sent.
#[test]
fn a_transient_local_late_join_both_ways() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("latched");
    let (peer_port, rpl_port) = (free_port(), free_port());
    let _publisher = Peer::start("latched_peer.py", &["publish", &peer_port.to_string()]);
    write_live(
        &d,
        "latched",
        r#"sensor description: string;
extern fn status(text: string);
@Described [description] { when description != "" { fire(); } }
$Tell { status("described: " + description); }
#@Described { join $Tell; }
"#,
        &format!(
            r#"[session]
connect = ["tcp/127.0.0.1:{peer_port}"]
listen = ["tcp/127.0.0.1:{rpl_port}"]
node = "latched"
[sensors.description]
topic = "/robot_description"
type = "std_msgs/msg/String"
qos = "latched"
[externs.status]
topic = "/status"
type = "std_msgs/msg/String"
qos = {{ reliability = "reliable", durability = "transient_local", depth = 1 }}
"#
        ),
    );
    let trace = d.join("latched.jsonl");
    let rpl = live_run(&d, "latched", &["--quiet", "--for", "10s"], false)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut rpl = Reap(rpl);
    // Well after RPL published its status, a late subscriber joins.
    std::thread::sleep(Duration::from_secs(4));
    let late = output_within(
        Command::new("python3")
            .arg(root().join("tests/py/latched_peer.py"))
            .args(["subscribe", &rpl_port.to_string()]),
        120,
        "the late subscriber",
    );
    let got = String::from_utf8_lossy(&late.stdout).trim().to_owned();
    let (status, err) = rpl.finish();
    assert!(status.success(), "{err}");
    let t = std::fs::read_to_string(&trace).unwrap();
    assert!(
        t.contains(r#""fn":"status","args":["described: <robot name='r1'/>"]"#),
        "RPL's sensor got the description published before it started:\n{t}\n{err}"
    );
    assert_eq!(
        got,
        r#""described: <robot name='r1'/>""#,
        "the late subscriber got RPL's latched status: {}\n{err}",
        String::from_utf8_lossy(&late.stderr)
    );
}

/// A run driven by a simulator's `/clock` (a Python peer, ten times faster
/// than real time): it starts at the clock's first reading, ticks as the
/// clock moves and not with the wall clock, runs 10 simulated seconds in
/// far less than 10 s, and its record replays offline identically.
#[test]
fn a_run_driven_by_clock() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("clock");
    let port = free_port();
    // 1000.25 s of simulated time, then 10 ms steps: 15 simulated seconds.
    let mut peer = Peer::start(
        "clock_peer.py",
        &[&port.to_string(), "1000.25", "10", "1500"],
    );
    write_live(
        &d,
        "sim",
        "@Tick every 1s;\n$Say { log(format(\"tick at {}\", time_of_day(clock()))); }\n#@Tick { join $Say; }\n",
        &format!("[session]\nconnect = [\"tcp/127.0.0.1:{port}\"]\nnode = \"sim\"\nuse_sim_time = true\n"),
    );
    let (trace, record) = (d.join("sim.jsonl"), d.join("sim.rec.jsonl"));
    let started = Instant::now();
    let rpl = live_run(&d, "sim", &["--quiet", "--for", "10s"], true)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut rpl = Reap(rpl);
    // The clock starts once RPL is waiting for it.
    std::thread::sleep(Duration::from_millis(1500));
    use std::io::Write;
    writeln!(peer.stdin).unwrap();
    let (status, err) = rpl.finish();
    let wall = started.elapsed();
    assert!(status.success(), "{err}");
    assert!(err.contains("waiting up to 30 s for /clock"), "{err}");
    // 1000 ticks, and the last one that shutdown runs.
    assert!(err.contains("1001 live ticks"), "{err}");
    assert!(err.contains("/clock readings"), "{err}");
    assert!(
        wall < Duration::from_secs(8),
        "10 simulated seconds took {wall:?} of wall time: {err}"
    );
    let t = std::fs::read_to_string(&trace).unwrap();
    let logs: Vec<&str> = t.lines().filter(|l| l.contains("\"fn\":\"log\"")).collect();
    // `every 1s` from the start: 1 s, 2 s, … 10 s in (the shutdown tick).
    assert_eq!(logs.len(), 10, "{t}");
    assert!(
        logs[0].contains(r#""t_ms":1000,"#) && logs[0].contains("tick at 00:16:41.250"),
        "the start is /clock's first reading: {}",
        logs[0]
    );
    assert_replays(&record);
}

/// RPL serves a ROS 2 service: a Python client made as rmw_zenoh makes
/// one (a query with the rmw attachment) calls `/arm`; each request is an
/// `@Arm(id, on)` event and the program's `arm_reply(id, …)` is the
/// response, with the request's sequence number and the client's gid in
/// its attachment. A request the program does not answer in time gets an
/// error reply. The run's record replays offline.
#[test]
fn a_service_served_by_rpl() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("serve");
    let port = free_port();
    write_live(
        &d,
        "arm",
        r#"@Arm(id: int, arm: bool);
extern fn arm_reply(id: int, ok: bool, message: string);
// Arming answers after a while; a request to disarm is never answered.
$Arming(id: int, arm: bool) {
    wait 50ms;
    if arm { arm_reply(id, true, format("armed by request {}", id)); }
}
#@Arm(id, arm) { join $Arming(id, arm); }
"#,
        &format!(
            r#"[session]
listen = ["tcp/127.0.0.1:{port}"]
node = "arm"
[services.Arm]
service = "/arm"
type = "std_srvs/srv/SetBool"
args = ["data"]
reply = "arm_reply"
result = ["success", "message"]
timeout_ms = 500
"#
        ),
    );
    let (trace, record) = (d.join("arm.jsonl"), d.join("arm.rec.jsonl"));
    let rpl = live_run(&d, "arm", &["--quiet", "--for", "6s"], true)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut rpl = Reap(rpl);
    let mut client = Command::new("python3");
    client
        .arg(root().join("tests/py/service_client.py"))
        .args([&port.to_string(), "/arm", "std_srvs/srv/SetBool"])
        .args([
            r#"{"data": true}"#,
            r#"{"data": false}"#,
            r#"{"data": true}"#,
        ]);
    let client = output_within(&mut client, 120, "the service client");
    let out = String::from_utf8_lossy(&client.stdout).into_owned();
    let (status, err) = rpl.finish();
    assert!(status.success(), "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.len(),
        3,
        "{out}\n{}\n{err}",
        String::from_utf8_lossy(&client.stderr)
    );
    let gid: Vec<u64> = (0..16).collect();
    assert_eq!(lines[0]["response"]["success"], true, "{out}");
    assert_eq!(
        lines[0]["response"]["message"], "armed by request 1",
        "{out}"
    );
    assert_eq!(
        (lines[0]["seq"].as_u64(), lines[0]["gid"].clone()),
        (Some(1), serde_json::json!(gid))
    );
    assert!(
        lines[1]["error"]
            .as_str()
            .unwrap_or("")
            .contains("request 2 was not answered within 500 ms"),
        "{out}"
    );
    assert_eq!(
        lines[2]["response"]["message"], "armed by request 3",
        "{out}"
    );
    assert_eq!(lines[2]["seq"].as_u64(), Some(3));
    assert!(
        err.contains("3 requests served (2 answered, 1 failed, 0 answers to no request)"),
        "{err}"
    );
    let t = std::fs::read_to_string(&trace).unwrap();
    assert!(
        t.contains(r#""dropped":"request""#),
        "the unanswered request is traced: {t}"
    );
    assert_replays(&record);
}

/// RPL drives a ROS 2 action: a Python Fibonacci server made as rcl_action
/// makes one on rmw_zenoh. The first call's goal is accepted, its feedback
/// raises `@Fed`, its result completes the call; the second call's
/// behaviour quits on its first feedback, which cancels the goal on the
/// server. The goals' status changes are in the trace, the keys carry the
/// service hashes ROS 2 publishes for Fibonacci, and the record replays.
#[test]
fn an_action_driven_with_feedback_and_a_cancel() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("action");
    jazzy_interfaces(&mut Command::new("python3"), &d);
    fib::interface(&d);
    let port = free_port();
    let mut server = Peer::start("action_server.py", &[&port.to_string()]);
    write_live(
        &d,
        "fib",
        r#"sensor go: bool;
extern async fn fib(order: int) -> bool;
@Fed(seq: [int; 64]);
@ShortDone;
@Go [go] { when go { fire(); } }
$Short { if fib(3) { log("fib 3 succeeded"); } emit ShortDone; }
$Long { let ok = fib(40); log("fib 40 ended"); }
#@Go { join $Short; }
#@ShortDone { join $Long; }
#@Fed(seq) { quit $Long; }
"#,
        &fib::client_binding(port, "fib"),
    );
    let out = live_run(&d, "fib", &["--for", "4s"], true)
        .output()
        .unwrap();
    drop(server.stdin);
    let report = server.lines.next().unwrap().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{err}");
    let j: serde_json::Value = serde_json::from_str(&report).unwrap();
    let t = std::fs::read_to_string(d.join("fib.jsonl")).unwrap();
    fib::assert_driven(&report, &format!("{stdout}\n{err}"), &t);
    // The hashes ROS 2 publishes for Fibonacci's SendGoal and GetResult.
    assert!(j["keys"]["send_goal"]
        .as_str()
        .unwrap()
        .ends_with("/RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557"));
    assert!(j["keys"]["get_result"]
        .as_str()
        .unwrap()
        .ends_with("/RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57"));
    let fed = t.lines().filter(|l| l.contains(r#""event":"Fed""#)).count();
    assert!(fed >= 2, "feedback events: {fed}\n{t}");
    assert_replays(&d.join("fib.rec.jsonl"));
}

/// RPL serves a ROS 2 action to a Python client made as rcl_action's:
/// each accepted goal is `@Fib(id, order)`; the program publishes feedback
/// through `fib_feedback(id, …)` and ends the goal through
/// `fib_result(id, ok, …)`. The client's cancel raises `@FibCancel(id)`,
/// and the program's result then ends the goal canceled. The record
/// replays.
#[test]
fn an_action_served_by_rpl() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("action-server");
    fib::interface(&d);
    let port = free_port();
    let binding = format!(
        "[session]\nlisten = [\"tcp/127.0.0.1:{port}\"]\n{}",
        fib::SERVER_BINDING
    );
    write_live(&d, "fibd", fib::SERVER, &binding);
    let rpl = live_run(&d, "fibd", &["--quiet", "--for", "6s"], true)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut rpl = Reap(rpl);
    let client = output_within(
        Command::new("python3")
            .arg(root().join("tests/py/action_client.py"))
            .arg(port.to_string()),
        120,
        "the action client",
    );
    let report = String::from_utf8_lossy(&client.stdout).into_owned();
    let (status, err) = rpl.finish();
    assert!(status.success(), "{err}");
    let err = format!("{err}\n{}", String::from_utf8_lossy(&client.stderr));
    let t = std::fs::read_to_string(d.join("fibd.jsonl")).unwrap();
    fib::assert_served(&report, &err, &t);
    // zenoh's status topic also showed goal 2 canceling.
    let j: serde_json::Value = serde_json::from_str(report.trim()).unwrap();
    assert!(
        j["goals"][1]["statuses"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!(3)),
        "canceling: {report}"
    );
    assert_replays(&d.join("fibd.rec.jsonl"));
}

/// The paused-call rule on an action: suspending the calling behaviour
/// cancels its goal (a ROS action cannot be paused), and resuming it sends
/// the same goal again under a new goal id, which then succeeds and
/// completes the call. The Python Fibonacci server sees two goals.
#[test]
fn a_suspended_action_is_cancelled_and_resent_on_resume() {
    let _turn = crate::turn_read();
    let Some(_) = python() else { return };
    let d = dir("action-pause");
    fib::interface(&d);
    let port = free_port();
    let mut server = Peer::start("action_server.py", &[&port.to_string()]);
    write_live(
        &d,
        "pause",
        r#"sensor go: bool;
extern async fn fib(order: int) -> bool;
@Fed(seq: [int; 64]);
@Go [go] { when go { fire(); } }
@Later every 3s;
var paused: int = 0;
$Long { if fib(20) { log("fib 20 succeeded"); } }
#@Go { join $Long; }
#@Fed(seq) { if paused == 0 && seq.len() >= 4 { paused = 1; suspend $Long; } }
#@Later { if paused == 1 { paused = 2; resume $Long; } }
"#,
        &fib::client_binding(port, "pause"),
    );
    let out = live_run(&d, "pause", &["--for", "8s"], false)
        .output()
        .unwrap();
    drop(server.stdin);
    let report = server.lines.next().unwrap().unwrap();
    let (stdout, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{err}");
    let j: serde_json::Value = serde_json::from_str(&report).unwrap();
    let goals = j["goals"].as_array().unwrap();
    assert_eq!(goals.len(), 2, "{report}\n{stdout}");
    // The first was cancelled when its behaviour was suspended …
    assert_eq!(goals[0]["status"], 5, "{report}");
    assert_eq!(
        j["cancels"].as_array().unwrap(),
        &[goals[0]["uuid"].clone()]
    );
    // … the same goal, resent under a new id on resume, succeeded.
    assert_eq!(
        (goals[1]["order"].as_i64(), goals[1]["status"].as_i64()),
        (Some(20), Some(4))
    );
    assert_ne!(goals[0]["uuid"], goals[1]["uuid"]);
    assert!(stdout.contains("fib 20 succeeded"), "{stdout}");
    let t = std::fs::read_to_string(d.join("pause.jsonl")).unwrap();
    assert_goals_traced(&t, &["paused", "cancel sent", "resent", "succeeded"]);
}
