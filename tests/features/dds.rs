//! ROS 2 over DDS against the real Cyclone DDS (the `cyclonedds` Python
//! binding ships the C library rmw_cyclonedds_cpp uses), named and typed
//! as a ROS 2 node would be. Both sides run inside a network namespace
//! the test creates, with only `lo` (rustdds has no unicast-only
//! discovery): no packet leaves the machine. `.ci/run` installs cyclonedds
//! and sets `RPL_REQUIRE_DDS=1`, so there a missing module or namespace
//! fails the test; elsewhere it skips, saying why.

use crate::fib;
use crate::process::{assert_replays, root, write_live, Reap};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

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

const PROGRAM: &str = include_str!("fixtures/dds_robot.rpl");

const BINDING: &str = include_str!("fixtures/dds_robot.bind.toml");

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
    fib::interface(&d);
    write_live(&d, "robot", PROGRAM, BINDING);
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
    fib::assert_driven(&report, &format!("{out}\n{err}"), &t);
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

const EXTRAS_PROGRAM: &str = include_str!("fixtures/dds_extras.rpl");

const EXTRAS_BINDING: &str = include_str!("fixtures/dds_extras.bind.toml");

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
    write_live(&d, "robot", EXTRAS_PROGRAM, EXTRAS_BINDING);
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
    fib::interface(&d);
    let binding = format!(
        "[session]\nprotocol = \"ros2-dds\"\n{}",
        fib::SERVER_BINDING
    );
    write_live(&d, "robot", fib::SERVER, &binding);
    let (report, out, err, t, record) = run_with(&ns, &d, "tests/py/dds_action_client.py");
    fib::assert_served(&report, &format!("{out}\n{err}"), &t);
    assert_replays(&record);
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
