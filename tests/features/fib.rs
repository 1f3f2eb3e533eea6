//! The Fibonacci action (`example_interfaces/action/Fibonacci`) that the
//! zenoh and the DDS tests drive and serve: its definition, the program
//! that serves it, the bindings, and what a client must see of it.
#![allow(dead_code)]

use std::path::Path;

/// Writes the action's definition under `d/share` (rosbags' store has no
/// actions; this is its three-line definition).
pub fn interface(d: &Path) {
    std::fs::create_dir_all(d.join("share/example_interfaces/action")).unwrap();
    std::fs::write(
        d.join("share/example_interfaces/action/Fibonacci.action"),
        "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n",
    )
    .unwrap();
}

/// Serves the action: each goal `@Fib(id, order)` computes one step each
/// 50 ms, with feedback after each; a cancel ends it early.
pub const SERVER: &str = r#"@Fib(id: int, order: int);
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

/// [`SERVER`]'s binding after a `[session]` table.
pub const SERVER_BINDING: &str = include_str!("fixtures/fib_server.bind.toml");

/// A client program's binding, connected to `port` as `node`: the
/// sensor `go` and the async extern `fib` calling the action, whose
/// feedback raises `@Fed(seq)`.
pub fn client_binding(port: u16, node: &str) -> String {
    include_str!("fixtures/fib_client.bind.toml")
        .replace("PORT", &port.to_string())
        .replace("NODE", node)
}

/// What the Fibonacci server reports of a client that sent two goals
/// (`fib(3)`, then `fib(40)` from a behaviour that quits on the first
/// feedback): the first succeeded, the second was cancelled, and the
/// run's stdout `out` and trace `t` say so.
pub fn assert_driven(report: &str, out: &str, t: &str) {
    let j: serde_json::Value = serde_json::from_str(report.trim())
        .unwrap_or_else(|e| panic!("{e}: the server's report {report}\n{out}"));
    let goals = j["goals"].as_array().unwrap();
    assert_eq!(goals.len(), 2, "{report}\n{out}");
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
    assert!(out.contains("fib 3 succeeded"), "{out}");
    assert!(
        !out.contains("fib 40 ended"),
        "the long goal's behaviour quit: {out}"
    );
    crate::process::assert_goals_traced(t, &["sent", "accepted", "succeeded", "cancel sent"]);
}

/// What a client of [`SERVER`] reports (`tests/py/action_client.py`,
/// `dds_action_client.py`): goal 1, order 5, succeeded with every step's
/// feedback; goal 2 cancelled after two feedbacks and ended canceled by
/// the program; the status topic gave both their statuses. `t` is RPL's
/// trace, `err` its stderr (for the messages).
pub fn assert_served(report: &str, err: &str, t: &str) {
    let j: serde_json::Value = serde_json::from_str(report.trim())
        .unwrap_or_else(|e| panic!("{e}: the client's report {report}\n{err}"));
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
    // The status topic: accepted … succeeded, and … canceling, canceled.
    let st = |i: usize| g[i]["statuses"].as_array().unwrap().clone();
    assert_eq!(st(0).last(), Some(&serde_json::json!(4)), "{report}");
    assert!(st(0).contains(&serde_json::json!(2)), "executing: {report}");
    assert_eq!(st(1).last(), Some(&serde_json::json!(5)), "{report}");
    crate::process::assert_goals_traced(
        t,
        &[
            "accepted",
            "executing",
            "canceling",
            "succeeded",
            "canceled",
        ],
    );
}
