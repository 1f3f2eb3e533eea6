//! End to end on loopback: `rpl run --live` as a child process against a
//! plant that is a real zenoh session in this test, on 127.0.0.1 only,
//! with multicast scouting off. The plant publishes sensor messages in
//! rmw_zenoh's key format, serves the dock service as a queryable and
//! checks what the robot publishes; then Ctrl-C (SIGINT) stops the run,
//! and the record it wrote replays identically.

use crate::common::exited;
use crate::poll::until;
use crate::process::{free_port, root, sigint};
use rpl_bridge::cdr;
use rpl_bridge::iface::{self, MsgType, Store};
use rpl_bridge::plan::Plan;
use rpl_bridge::rihs;
use rpl_bytecode::{Type, Value};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn rpl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rpl"))
}

fn plant(port: u16) -> zenoh::Session {
    crate::loopback::listening(port)
}

fn key(topic: &str, m: &MsgType) -> String {
    format!(
        "0/{topic}/{}/{}",
        iface::dds_name(&m.name),
        rihs::message_hash(m)
    )
}

/// A plan that reads or writes every field named, as floats, bools or
/// strings, in the built-in types (no folder needed).
fn plan(name: &str, fields: &[(&str, Type)]) -> Plan {
    let m = Store::new(Vec::new()).message(name).unwrap();
    Plan::new(&m, fields, &[]).unwrap()
}

fn twist() -> Plan {
    let f = Type::Float;
    plan(
        "geometry_msgs/msg/Twist",
        &[
            ("linear.x", f),
            ("linear.y", f),
            ("linear.z", f),
            ("angular.x", f),
            ("angular.y", f),
            ("angular.z", f),
        ],
    )
}

fn dir(name: &str) -> PathBuf {
    crate::process::dir("live", name)
}

fn binding(port: u16) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ros2/patrol.bind.toml"),
    )
    .unwrap();
    text.replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"))
        .replace("timeout_ms = 60000", "timeout_ms = 5000")
}

fn wait_exit(mut child: Child, secs: u64) -> (std::process::ExitStatus, String, String) {
    let t = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut out = String::new();
            let mut err = String::new();
            child
                .stdout
                .take()
                .unwrap()
                .read_to_string(&mut out)
                .unwrap();
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status, out, err);
        }
        if t.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            panic!("the live run did not stop within {secs} s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_live_run_drives_the_plant_and_replays_offline() {
    let _turn = crate::turn_read();
    let port = free_port();
    let plant = plant(port);
    let d = dir("patrol");
    let bind = d.join("patrol.bind.toml");
    std::fs::write(&bind, binding(port)).unwrap();
    let (record, trace) = (d.join("rec.jsonl"), d.join("trace.jsonl"));

    // What the robot commands, and the dock service.
    let cmd_vel: Arc<Mutex<Vec<Vec<Value>>>> = Arc::default();
    let seen = cmd_vel.clone();
    let _sub = plant
        .declare_subscriber(key("cmd_vel", &twist().msg))
        .callback(move |s| {
            let v = cdr::decode(&twist(), &s.payload().to_bytes()).expect("cmd_vel is CDR");
            seen.lock().unwrap().push(v);
        })
        .wait()
        .unwrap();
    let docked = Arc::new(Mutex::new(0u32));
    let d2 = docked.clone();
    let trigger = Store::new(Vec::new())
        .service("std_srvs/srv/Trigger")
        .unwrap();
    let srv_key = format!(
        "0/dock/{}/{}",
        iface::dds_name(&trigger.name),
        rihs::service_hash(&trigger)
    );
    let response = Plan::new(
        &trigger.response,
        &[("success", Type::Bool), ("message", Type::String)],
        &[],
    )
    .unwrap();
    let _dock = plant
        .declare_queryable(srv_key.clone())
        .callback(move |q| {
            *d2.lock().unwrap() += 1;
            assert!(
                q.attachment().is_some(),
                "rmw_zenoh queries carry an attachment"
            );
            let reply = cdr::encode(&response, &[Value::Int(1), Value::from("docked")]).unwrap();
            q.reply(q.key_expr().clone(), reply).wait().unwrap();
        })
        .wait()
        .unwrap();

    let child = rpl()
        .args(["run", "examples/ros2/patrol.rpl", "--live"])
        .arg(&bind)
        .arg("--record")
        .arg(&record)
        .arg("--trace")
        .arg(&trace)
        .args(["--period", "10ms", "--start", "08:00", "--color", "never"])
        // Bounded, so that a failed test leaves no run behind.
        .args(["--for", "120s"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rpl starts");

    // ROS 2 graph tools see the node through its liveliness token.
    // (Subscriptions are declared once the VM runs: wait for the last.)
    until(20, "the liveliness tokens", || {
        plant
            .liveliness()
            .get("@ros2_lv/0/**")
            .wait()
            .map(|r| {
                r.iter().any(|reply| {
                    reply
                        .result()
                        .is_ok_and(|s| s.key_expr().as_str().contains("/MS/%/%/patrol/%go/"))
                })
            })
            .unwrap_or(false)
    });
    let toks: Vec<String> = plant
        .liveliness()
        .get("@ros2_lv/0/**")
        .wait()
        .unwrap()
        .iter()
        .filter_map(|r| r.result().ok().map(|s| s.key_expr().to_string()))
        .collect();
    for part in [
        "/0/0/NN/%/%/patrol",
        "/MS/%/%/patrol/%battery/std_msgs::msg::dds_::Float64_/",
        "/MP/%/%/patrol/%cmd_vel/geometry_msgs::msg::dds_::Twist_/",
        "/SC/%/%/patrol/%dock/std_srvs::srv::dds_::Trigger_/",
    ] {
        assert!(
            toks.iter().any(|t| t.contains(part)),
            "no token with {part} in {toks:?}"
        );
    }

    let put = |topic: &str, p: &Plan, v: &[Value]| {
        plant
            .put(key(topic, &p.msg), cdr::encode(p, v).unwrap())
            .wait()
            .unwrap();
    };
    let (tw, bool_msg, float_msg) = (
        twist(),
        plan("std_msgs/msg/Bool", &[("data", Type::Bool)]),
        plan("std_msgs/msg/Float64", &[("data", Type::Float)]),
    );
    // A goal: the robot cruises at the commanded speed.
    let mut go = vec![Value::Float(0.0); 6];
    go[0] = Value::Float(0.3);
    until(10, "the subscriber to /go to match", || {
        put("go", &tw, &go);
        std::thread::sleep(Duration::from_millis(50));
        cmd_vel
            .lock()
            .unwrap()
            .iter()
            .any(|v| v[0] == Value::Float(0.3))
    });
    let twist = cmd_vel.lock().unwrap().last().cloned().unwrap();
    assert_eq!(
        twist[5],
        Value::Float(0.0),
        "angular.z from drive's second argument"
    );
    // The bumper: the robot backs off.
    put("bumper", &bool_msg, &[Value::Int(1)]);
    until(5, "backing off", || {
        cmd_vel
            .lock()
            .unwrap()
            .iter()
            .any(|v| v[0] == Value::Float(-0.2))
    });
    // A low battery: the robot docks through the service.
    put("battery", &float_msg, &[Value::Float(0.1)]);
    until(5, "the dock call", || *docked.lock().unwrap() == 1);
    // A burst of goals right before Ctrl-C: every one the bridge received
    // is applied before the run ends.
    for _ in 0..40 {
        put("go", &tw, &go);
    }
    // A payload that is not CDR is counted and reported, never silent.
    plant
        .put(key("battery", &float_msg.msg), vec![9u8, 9])
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    sigint(&child);
    let (status, out, err) = wait_exit(child, 20);
    assert!(status.success(), "clean exit after SIGINT: {status}\n{err}");
    assert!(
        out.contains("docked: true"),
        "the dock reply completed the call:\n{out}"
    );
    assert!(out.contains("bridge: dropped message"), "{out}");
    let summary = err
        .lines()
        .find(|l| l.contains("bridge:"))
        .expect("a bridge summary");
    assert!(
        summary.contains("1 bad, 0 dropped at a full queue"),
        "{summary}"
    );
    assert!(summary.contains("1 calls (1 replied"), "{summary}");

    // Every /go the bridge received reached the VM.
    let received: u64 = summary
        .split(" messages received")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("a received count");
    let trace_text = std::fs::read_to_string(&trace).unwrap();
    let host_events = trace_text
        .lines()
        .filter(|l| l.contains("\"kind\":\"event\"") && l.contains("\"source\":\"host\""))
        .count() as u64;
    let sensor_msgs = 3; // bumper, battery, and the bad battery payload
    assert_eq!(host_events + sensor_msgs, received, "{summary}");
    assert!(
        trace_text.contains("\"kind\":\"bridge\""),
        "the bad payload is in the JSONL trace"
    );

    // The record replays offline, bit for bit.
    let replay = rpl()
        .arg("replay")
        .arg(&record)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&replay.stderr);
    assert!(replay.status.success(), "{msg}");
    assert!(msg.contains("replay identical"), "{msg}");
}

#[test]
fn binding_errors_stop_the_run_before_anything_connects() {
    let _turn = crate::turn_read();
    let d = dir("bad");
    let bind = d.join("bad.bind.toml");
    std::fs::write(
        &bind,
        "[session]\nconnect = [\"tcp/127.0.0.1:1\"]\n\n[sensors.battery]\ntopic = \"/battery\"\ntype = \"std_msgs/msg/Float32\"\n",
    )
    .unwrap();
    let out = rpl()
        .args(["run", "examples/ros2/patrol.rpl", "--live"])
        .arg(&bind)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = exited(&out, 1);
    assert!(
        err.contains(
            "bad.bind.toml:6: `sensors.battery.type`: message type `std_msgs/msg/Float32`: no definition of `std_msgs/msg/Float32`"
        ),
        "{err}"
    );
    assert!(!err.contains("live:"), "nothing connected: {err}");
}

/// A live run whose router is not there says so a few seconds after the
/// start, on stderr, in the JSONL trace and in the summary, instead of
/// running silently with no messages.
#[test]
fn a_run_that_reaches_no_router_warns() {
    let _turn = crate::turn_read();
    let d = dir("alone");
    let bind = d.join("alone.bind.toml");
    let port = free_port();
    let text = std::fs::read_to_string(root().join("examples/ros2/patrol.bind.toml"))
        .unwrap()
        .replace("7447", &port.to_string());
    std::fs::write(&bind, text).unwrap();
    let trace = d.join("alone.jsonl");
    let out = rpl()
        .args([
            "run",
            "examples/ros2/patrol.rpl",
            "--quiet",
            "--for",
            "4s",
            "--live",
        ])
        .arg(&bind)
        .arg("--trace")
        .arg(&trace)
        .current_dir(root())
        .output()
        .unwrap();
    let err = exited(&out, 0);
    assert!(
        err.contains("warning: no zenoh router or peer reached 3 s after the start"),
        "{err}"
    );
    assert!(
        err.contains("  no zenoh router or peer was reached 3 s after the start"),
        "{err}"
    );
    let t = std::fs::read_to_string(&trace).unwrap();
    let w: Vec<serde_json::Value> = t
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|j: &serde_json::Value| j["kind"] == "bridge")
        .collect();
    assert_eq!(w.len(), 1, "{t}");
    assert_eq!(w[0]["warning"], "unreached");
}
