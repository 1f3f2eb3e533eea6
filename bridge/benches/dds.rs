//! The DDS round trip against the real Cyclone DDS: a Cyclone pinger (the
//! cyclonedds Python binding) sends `std_msgs/Int64` on `rt/x` and times
//! its return on `rt/act`, echoed once by a Cyclone ponger (the floor) and
//! once by RPL (a sensor that fires a publishing behaviour, 1 ms ticks),
//! in the same run, timed by the same pinger. Runs inside a network
//! namespace with only `lo` (it re-executes itself there: root), as
//! tests/features/dds.rs does. `cargo bench -p rpl-bridge --features dds --bench dds [-- N]`.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

/// Publishes each new reading of `x` back through `act`.
const PROGRAM: &str = include_str!("echo.rpl");

fn py() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/py/dds_ping.py")
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * p).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

fn ping(n: usize) -> Vec<f64> {
    let out = Command::new("python3")
        .arg(py())
        .args(["ping", &n.to_string()])
        .output()
        .unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or_default()
}

fn row(name: &str, mut v: Vec<f64>, n: usize) {
    println!(
        "| {name} | {} / {n} | {:.0} µs | {:.0} µs | {:.0} µs |",
        v.len(),
        pct(&mut v, 0.5),
        pct(&mut v, 0.99),
        pct(&mut v, 1.0)
    );
}

fn inside(n: usize) {
    println!("| echo | returned | p50 | p99 | max |\n|---|---|---|---|---|");
    // The floor: Cyclone echoes.
    let mut pong = Command::new("python3")
        .arg(py())
        .arg("pong")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(pong.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "ready");
    let floor = ping(n);
    drop(pong.stdin.take());
    let _ = pong.wait();
    row("Cyclone DDS (Python), the floor", floor, n);
    // RPL echoes, over rustdds.
    let text = "[session]\nprotocol = \"ros2-dds\"\n[sensors.x]\ntopic = \"/x\"\ntype = \"std_msgs/msg/Int64\"\n[externs.act]\ntopic = \"/act\"\ntype = \"std_msgs/msg/Int64\"\n";
    let program = rpl::from_source(PROGRAM, "bench.rpl").unwrap();
    let module = program.module().clone();
    let binding = rpl_bridge::binding::Binding::parse(text, "bench.bind.toml", &module).unwrap();
    let mut bridge = rpl_bridge::live::Bridge::open(&binding, &module).unwrap();
    let mut linker = rpl::Linker::new();
    bridge.link(&binding, &module, &mut linker);
    let config = rpl::Config {
        period_us: 1000,
        ..rpl::Config::default()
    };
    let vm = rpl::Vm::new(program, linker, config).unwrap();
    let rt = rpl::runtime::Runtime::builder(vm).spawn().unwrap();
    let inputs = rt.inputs();
    bridge
        .start(&binding, move |i| inputs.send(i).map_err(|e| e.to_string()))
        .unwrap();
    let lat = ping(n);
    bridge.stop_receiving();
    let done = rt.shutdown();
    drop(done.vm);
    let stats = bridge.stats();
    bridge.close();
    row("RPL over rustdds, 1 ms ticks", lat, n);
    println!("bridge: {stats:?}");
}

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(2000);
    if std::env::var_os("RPL_DDS_BENCH_INSIDE").is_some() {
        return inside(n);
    }
    let ns = format!("rpl-dds-bench-{}", std::process::id());
    let ip = |args: &[&str]| {
        Command::new("ip")
            .args(args)
            .status()
            .is_ok_and(|s| s.success())
    };
    if !ip(&["netns", "add", &ns]) {
        eprintln!("skipped: no network namespace (`ip netns` needs root)");
        return;
    }
    for a in [
        vec!["link", "set", "lo", "up"],
        vec!["link", "set", "lo", "multicast", "on"],
        vec!["route", "add", "224.0.0.0/4", "dev", "lo"],
    ] {
        let mut args = vec!["netns", "exec", ns.as_str(), "ip"];
        args.extend(a);
        assert!(ip(&args));
    }
    let exe = std::env::current_exe().unwrap();
    let st = Command::new("ip")
        .args(["netns", "exec", &ns])
        .arg(exe)
        .arg(n.to_string())
        .env("RPL_DDS_BENCH_INSIDE", "1")
        .env(
            "CYCLONEDDS_URI",
            r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>"#,
        )
        .status();
    let _ = ip(&["netns", "delete", &ns]);
    assert!(st.is_ok_and(|s| s.success()));
}
