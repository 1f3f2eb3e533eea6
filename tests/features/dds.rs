//! ROS 2 over DDS against the real Cyclone DDS (the `cyclonedds` Python
//! binding ships the C library rmw_cyclonedds_cpp uses), named and typed
//! as a ROS 2 node would be. Both sides run inside a network namespace
//! the test creates, with only `lo` (rustdds has no unicast-only
//! discovery): no packet leaves the machine. `.ci/run` installs cyclonedds
//! and sets `RPL_REQUIRE_DDS=1`, so there a missing module or namespace
//! fails the test; elsewhere it skips, saying why.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn skip(why: &str) {
    assert!(
        std::env::var_os("RPL_REQUIRE_DDS").is_none(),
        "RPL_REQUIRE_DDS is set but {why}"
    );
    eprintln!("skipped: {why}");
}

/// A network namespace with only loopback (multicast on), removed when
/// dropped.
struct Netns(String);

impl Netns {
    fn new(tag: &str) -> Option<Netns> {
        let name = format!("rpl-dds-{tag}-{}", std::process::id());
        let ok = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .status()
                .is_ok_and(|s| s.success())
        };
        if !ok(&["netns", "add", &name]) {
            return None;
        }
        let ns = Netns(name);
        for args in [
            vec!["link", "set", "lo", "up"],
            vec!["link", "set", "lo", "multicast", "on"],
            vec!["route", "add", "224.0.0.0/4", "dev", "lo"],
        ] {
            let mut a = vec!["netns", "exec", ns.0.as_str(), "ip"];
            a.extend(args);
            if !ok(&a) {
                return None;
            }
        }
        Some(ns)
    }

    fn command(&self, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.0, program]);
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "delete", &self.0])
            .status();
    }
}

struct Reap(std::process::Child);
impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

const PROGRAM: &str = r#"
type Header = { stamp: duration, frame_id: string };
type Battery = { header: Header, percentage: float, cell_voltage: [float; 16] };
type V = { x: float, y: float, z: float };
type Twist = { linear: V, angular: V };
sensor battery: Battery;
extern fn drive(cmd: Twist);
extern async fn dock() -> bool;
extern async fn fib(order: int) -> bool;
var acted: bool = false;
@Docked;
@ShortDone;
@Fed(seq: [int; 64]);
@Arm(id: int, arm: bool);
extern fn arm_reply(id: int, ok: bool, message: string);
@Low [battery] (pct: float, cells: int) {
    when battery.header.frame_id != "" && battery.percentage < 0.2 {
        fire(battery.percentage, battery.cell_voltage.len());
    }
}
$Report(pct: float, cells: int) {
    drive(Twist { linear: V { x: pct, y: float(cells), z: 0.0 }, angular: V { x: 0.0, y: 0.0, z: secs(battery.header.stamp) } });
    if dock() {
        log("docked");
        if !acted { acted = true; emit Docked; }
    }
}
$Short { if fib(3) { log("fib 3 succeeded"); } emit ShortDone; }
$Long { let ok = fib(40); log("fib 40 ended"); }
#@Docked { join $Short; }
#@ShortDone { join $Long; }
#@Fed(seq) { quit $Long; }
$Arming(id: int, arm: bool) { arm_reply(id, arm, format("armed by request {}", id)); }
#@Low(pct, cells) { join $Report(pct, cells); }
#@Arm(id, arm) { join $Arming(id, arm); }
"#;

const BINDING: &str = r#"
[session]
protocol = "ros2-dds"
node = "dds_robot"
interfaces = ["share"]
[sensors.battery]
topic = "/battery_state"
type = "sensor_msgs/msg/BatteryState"
[externs.drive]
topic = "/cmd_vel"
type = "geometry_msgs/msg/Twist"
[externs.dock]
service = "/dock"
type = "std_srvs/srv/Trigger"
timeout_ms = 10000
[externs.fib]
action = "/fibonacci"
type = "example_interfaces/action/Fibonacci"
args = ["order"]
feedback = "Fed"
feedback_args = ["sequence"]
[services.Arm]
service = "/arm"
type = "std_srvs/srv/SetBool"
args = ["data"]
reply = "arm_reply"
result = ["success", "message"]
"#;

/// BatteryState in and Twist out, a Trigger RPL calls, a SetBool it serves
/// and a Fibonacci action it drives (one goal to success with feedback, one
/// cancelled when its behaviour quits), all against Cyclone DDS; the record
/// replays offline.
#[test]
fn cyclone_dds_topics_and_services_both_ways() {
    let _turn = crate::turn_write();
    let Some((ns, d)) = setup("topics") else {
        return;
    };
    fibonacci_action(&d);
    std::fs::write(d.join("robot.rpl"), PROGRAM).unwrap();
    std::fs::write(d.join("robot.bind.toml"), BINDING).unwrap();
    let (report, out, err, t, record) = run_with(&ns, &d, "tests/py/dds_peer.py");
    let j: serde_json::Value =
        serde_json::from_str(&report).unwrap_or_else(|e| panic!("{e}: {report}\n{out}\n{err}"));
    // BatteryState in (percentage 0.1, 3 cells, stamped 12.5 s), Twist out.
    assert!(
        j["twists"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!([0.1_f32 as f64, 3.0, 12.5])),
        "{report}\n{out}\n{err}"
    );
    // RPL called the Cyclone-served Trigger with its request header.
    assert!(!j["dock"].as_array().unwrap().is_empty(), "{report}\n{err}");
    assert!(out.contains("docked"), "{out}\n{err}");
    // The Cyclone client's SetBool reached RPL and came back matched.
    assert_eq!(j["arm"]["success"], true, "{report}\n{err}");
    assert!(
        j["arm"]["message"]
            .as_str()
            .unwrap()
            .starts_with("armed by request"),
        "{report}"
    );
    // The action: the short goal succeeded with feedback, the long one was
    // cancelled on the server when its behaviour quit.
    let goals = j["goals"].as_array().unwrap();
    assert_eq!(goals.len(), 2, "{report}\n{out}\n{err}");
    assert_eq!(
        (goals[0]["order"].as_i64(), goals[0]["status"].as_i64()),
        (Some(3), Some(4)),
        "{report}"
    );
    assert_eq!(
        (goals[1]["order"].as_i64(), goals[1]["status"].as_i64()),
        (Some(40), Some(5)),
        "{report}"
    );
    assert_eq!(
        j["cancels"].as_array().unwrap(),
        &[goals[1]["uuid"].clone()],
        "{report}"
    );
    assert!(out.contains("fib 3 succeeded"), "{out}\n{err}");
    assert!(!out.contains("fib 40 ended"), "{out}");
    for goal in ["sent", "accepted", "succeeded", "cancel sent"] {
        assert!(
            t.contains(&format!(r#""goal":"{goal}""#)),
            "{goal} is traced:\n{t}"
        );
    }
    assert!(t.contains(r#""event":"Fed""#), "feedback raised @Fed:\n{t}");
    // The peer's twist reader says its type hash is all zeros: warned of,
    // once; its battery writer's real hash is not.
    let warned: Vec<&str> = t
        .lines()
        .filter(|l| l.contains(r#""warning":"type""#))
        .collect();
    assert_eq!(warned.len(), 1, "{t}");
    assert!(
        warned[0].contains("rt/cmd_vel") && warned[0].contains("RIHS01_0000"),
        "{}",
        warned[0]
    );
    assert_replays(&record);
}

const EXTRAS_PROGRAM: &str = r#"
sensor go: bool;
extern async fn late() -> bool;
extern async fn slow() -> bool;
extern async fn never() -> bool;
@Go [go] { when go { fire(); } }
$Late { if late() { log(format("late answered at {}", time_of_day(clock()))); } }
$Slow { let ok = slow() within 300ms else false; log(format("slow answered {}", ok)); }
$Never { let ok = never(); log("never answered"); }
#@Go { join $Late; join $Slow; join $Never; }
"#;

const EXTRAS_BINDING: &str = r#"
[session]
protocol = "ros2-dds"
node = "extras"
interfaces = ["share"]
use_sim_time = true
rosout = true
[sensors.go]
topic = "/go"
type = "std_msgs/msg/Bool"
initial = true
[externs.late]
service = "/late"
type = "std_srvs/srv/Trigger"
wait_ms = 10000
[externs.slow]
service = "/slow"
type = "std_srvs/srv/Trigger"
control = "/notices"
[externs.never]
service = "/never"
type = "std_srvs/srv/Trigger"
wait_ms = 300
"#;

/// The rest of a graph over DDS, against Cyclone: ticks follow the
/// simulator's `/clock`, `log` lines reach `/rosout`, a call that times out
/// sends its cancel notice on its `control` topic, a call with `wait_ms`
/// waits for a server that comes up late and is answered, and one whose
/// server never comes fails as not available. The record replays.
#[test]
fn cyclone_dds_clock_rosout_control_and_wait() {
    let _turn = crate::turn_write();
    let Some((ns, d)) = setup("extras") else {
        return;
    };
    std::fs::write(d.join("robot.rpl"), EXTRAS_PROGRAM).unwrap();
    std::fs::write(d.join("robot.bind.toml"), EXTRAS_BINDING).unwrap();
    let (report, out, err, t, record) = run_with(&ns, &d, "tests/py/dds_extras.py");
    let j: serde_json::Value =
        serde_json::from_str(&report).unwrap_or_else(|e| panic!("{e}: {report}\n{out}\n{err}"));
    let rosout = j["rosout"].as_array().unwrap();
    let late = rosout
        .iter()
        .find(|m| {
            m["msg"]
                .as_str()
                .unwrap_or("")
                .starts_with("late answered at 00:16:4")
        })
        .unwrap_or_else(|| {
            panic!("the late answer on /rosout, at simulated time: {report}\n{out}\n{err}\n{t}")
        });
    assert_eq!(
        (late["name"].as_str(), late["level"].as_i64()),
        (Some("extras"), Some(20))
    );
    assert!(j["late"].as_i64().unwrap() >= 1, "{report}");
    assert!(
        j["notices"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n["action"] == "cancel" && n["service"] == "/slow"),
        "{report}"
    );
    assert!(out.contains("slow answered false"), "{out}");
    assert!(err.contains("/clock readings"), "{err}");
    assert!(
        t.contains("is not available: discovery found no reader"),
        "the call without a server failed as not available:\n{t}"
    );
    assert!(!out.contains("never answered"), "{out}");
    assert_replays(&record);
}

const SERVER_PROGRAM: &str = r#"
@Fib(id: int, order: int);
@FibCancel(id: int);
extern fn fib_feedback(id: int, seq: [int; 64]);
extern fn fib_result(id: int, ok: bool, seq: [int; 64]);
var stop: bool = false;
// One step each 50 ms, feedback after each; a cancel ends it early.
$Compute(id: int, order: int) {
    stop = false;
    let seq: [int; 64] = [0, 1];
    let k = 0;
    while k < order && !stop {
        wait 50ms;
        seq.push(seq[seq.len() - 1] + seq[seq.len() - 2]);
        fib_feedback(id, seq);
        k += 1;
    }
    fib_result(id, !stop, seq);
}
#@Fib(id, order) { join $Compute(id, order); }
#@FibCancel(id) { stop = true; }
"#;

const SERVER_BINDING: &str = r#"
[session]
protocol = "ros2-dds"
node = "fibd"
interfaces = ["share"]
[actions.Fib]
action = "/fibonacci"
type = "example_interfaces/action/Fibonacci"
args = ["order"]
feedback = "fib_feedback"
feedback_args = ["sequence"]
result = "fib_result"
result_args = ["sequence"]
cancel = "FibCancel"
"#;

/// RPL serves a Fibonacci action to a Cyclone DDS client made as
/// rcl_action's: goal 1 runs to success with every step's feedback, goal 2
/// is cancelled by the client and ended canceled by the program; the
/// status topic gives both their statuses, and the record replays.
#[test]
fn cyclone_dds_client_drives_an_action_rpl_serves() {
    let _turn = crate::turn_write();
    let Some((ns, d)) = setup("serve-action") else {
        return;
    };
    fibonacci_action(&d);
    std::fs::write(d.join("robot.rpl"), SERVER_PROGRAM).unwrap();
    std::fs::write(d.join("robot.bind.toml"), SERVER_BINDING).unwrap();
    let (report, out, err, t, record) = run_with(&ns, &d, "tests/py/dds_action_client.py");
    let j: serde_json::Value =
        serde_json::from_str(&report).unwrap_or_else(|e| panic!("{e}: {report}\n{out}\n{err}"));
    let g = j["goals"].as_array().unwrap();
    assert_eq!(g.len(), 2, "{report}");
    assert_eq!(g[0]["accepted"], true, "{report}\n{err}");
    assert_eq!(g[0]["status"], 4, "{report}\n{err}");
    assert_eq!(
        g[0]["sequence"],
        serde_json::json!([0, 1, 1, 2, 3, 5, 8]),
        "{report}"
    );
    assert_eq!(g[0]["feedback"].as_array().unwrap().len(), 5, "{report}");
    assert_eq!(g[1]["cancel_code"], 0, "{report}");
    assert_eq!(g[1]["status"], 5, "{report}\n{err}");
    assert!(g[1]["sequence"].as_array().unwrap().len() < 32, "{report}");
    let st = |i: usize| g[i]["statuses"].as_array().unwrap().clone();
    assert_eq!(st(0).last(), Some(&serde_json::json!(4)), "{report}");
    assert!(st(0).contains(&serde_json::json!(2)), "executing: {report}");
    assert_eq!(st(1).last(), Some(&serde_json::json!(5)), "{report}");
    for goal in [
        "accepted",
        "executing",
        "canceling",
        "succeeded",
        "canceled",
    ] {
        assert!(
            t.contains(&format!(r#""goal":"{goal}""#)),
            "{goal} is traced:\n{t}"
        );
    }
    assert_replays(&record);
}

/// `example_interfaces/action/Fibonacci`, which rosbags' store lacks.
fn fibonacci_action(d: &Path) {
    std::fs::create_dir_all(d.join("share/example_interfaces/action")).unwrap();
    std::fs::write(
        d.join("share/example_interfaces/action/Fibonacci.action"),
        "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n",
    )
    .unwrap();
}

/// Skips (saying why) unless Python's cyclonedds and a network namespace
/// are at hand; else the namespace and a fresh folder with the Jazzy
/// interfaces in `share`.
fn setup(name: &str) -> Option<(Netns, std::path::PathBuf)> {
    let py_ok = Command::new("python3")
        .args(["-c", "import cyclonedds.domain, rosbags"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !py_ok {
        skip("python3 lacks cyclonedds or rosbags (pip install cyclonedds rosbags)");
        return None;
    }
    let Some(ns) = Netns::new(name) else {
        skip("no network namespace could be made (`ip netns` needs root)");
        return None;
    };
    let d = std::env::temp_dir().join(format!("rpl-dds-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let st = Command::new("python3")
        .arg(root().join("tests/py/interfaces.py"))
        .arg(d.join("share"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    Some((ns, d))
}

/// Starts `peer` and then `rpl run robot.rpl --live robot.bind.toml` in
/// `ns`, takes the peer's report line and stops the run: (report, RPL's
/// stdout, its stderr, its JSONL trace, the record's path).
fn run_with(
    ns: &Netns,
    d: &Path,
    peer: &str,
) -> (String, String, String, String, std::path::PathBuf) {
    let mut child = ns
        .command("python3")
        .arg(root().join(peer))
        .env("PYTHONPATH", root().join("tests/py"))
        .env(
            "CYCLONEDDS_URI",
            r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>"#,
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().and_then(Result::ok).unwrap_or_default();
    let mut child = Reap(child);
    if first != "ready" {
        let mut err = String::new();
        let _ = std::io::Read::read_to_string(&mut child.0.stderr.take().unwrap(), &mut err);
        panic!("the Cyclone peer did not start: {first}\n{err}");
    }
    let (record, trace) = (d.join("robot.rec.jsonl"), d.join("robot.jsonl"));
    let rpl = ns
        .command(env!("CARGO_BIN_EXE_rpl"))
        .arg("run")
        .arg(d.join("robot.rpl"))
        .args(["--for", "60s", "--live"])
        .arg(d.join("robot.bind.toml"))
        .arg("--record")
        .arg(&record)
        .arg("--trace")
        .arg(&trace)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut rpl = Reap(rpl);
    let report = lines.next().and_then(Result::ok).unwrap_or_default();
    let _ = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", rpl.0.id())])
        .status();
    let _ = rpl.0.wait();
    let (mut out, mut err) = (String::new(), String::new());
    let _ = std::io::Read::read_to_string(&mut rpl.0.stdout.take().unwrap(), &mut out);
    let _ = std::io::Read::read_to_string(&mut rpl.0.stderr.take().unwrap(), &mut err);
    let t = std::fs::read_to_string(&trace).unwrap_or_default();
    (report, out, err, t, record)
}

/// `rpl replay` of `record` says it replays identically.
fn assert_replays(record: &Path) {
    let replay = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .arg("replay")
        .arg(record)
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&replay.stderr);
    assert!(
        replay.status.success() && msg.contains("replay identical"),
        "{msg}"
    );
}
