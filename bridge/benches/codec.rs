//! Decoding and encoding a message through its compiled plan: `Twist` (six
//! floats in two nested records) and a `LaserScan` of 720 ranges (a header,
//! scalars and two float32 sequences), against rosbags' Python CDR in the
//! same run as the floor (BENCHMARKS.md, "Interfaces from definitions").
//! `cargo bench -p rpl-bridge --bench codec`.
//!
//! LaserScan's definition comes from rosbags' Jazzy store, written out by
//! `tests/py/interfaces.py` (no ROS files are shipped); without python3 and
//! rosbags the LaserScan rows and the floor are skipped, saying so.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rpl_bridge::binding::Binding;
use rpl_bytecode::Value;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;

const PROGRAM: &str = "
type V = { x: float, y: float, z: float };
type Twist = { linear: V, angular: V };
type Header = { stamp: duration, frame_id: string };
type Scan = { header: Header, angle_min: float, angle_max: float,
              angle_increment: float, range_min: float, range_max: float,
              ranges: [float; 720], intensities: [float; 720] };
sensor cmd: Twist;
sensor scan: Scan;
";

const BINDING: &str = r#"
[session]
interfaces = ["share"]
[sensors.cmd]
topic = "/cmd_vel"
type = "geometry_msgs/msg/Twist"
[sensors.scan]
topic = "/scan"
type = "sensor_msgs/msg/LaserScan"
"#;

const TWIST_ONLY: &str = r#"
[sensors.cmd]
topic = "/cmd_vel"
type = "geometry_msgs/msg/Twist"
"#;

/// The interface files of rosbags' Jazzy store, if python3 has rosbags.
fn share() -> Option<PathBuf> {
    let out = std::env::temp_dir().join(format!("rpl-bench-codec-{}", std::process::id()));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/py/interfaces.py");
    let ok = Command::new("python3")
        .arg(&script)
        .arg(out.join("share"))
        .stdout(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    ok.then_some(out)
}

fn twist_payload() -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    for x in [0.5f64, 0.0, 0.0, 0.0, 0.0, -0.25] {
        b.extend(x.to_le_bytes());
    }
    b
}

/// A LaserScan as a ROS driver writes it: stamp, frame, 720 ranges and
/// 720 intensities.
fn scan_payload() -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    b.extend(1_700_000_000i32.to_le_bytes());
    b.extend(250_000_000u32.to_le_bytes());
    let frame = b"laser\0";
    b.extend((frame.len() as u32).to_le_bytes());
    b.extend(frame);
    while (b.len() - 4) % 4 != 0 {
        b.push(0);
    }
    for x in [-2.35f32, 2.35, 0.00653, 0.0, 0.0, 0.12, 30.0] {
        b.extend(x.to_le_bytes());
    }
    for list in 0..2 {
        b.extend(720u32.to_le_bytes());
        for i in 0..720 {
            b.extend((i as f32 * 0.01 + list as f32).to_le_bytes());
        }
    }
    b
}

fn codec(c: &mut Criterion) {
    let module = rpl_compiler::compile(PROGRAM, "bench.rpl")
        .expect("the bench program compiles")
        .module;
    let dir = share();
    let binding = match &dir {
        Some(d) => Binding::parse(BINDING, &d.join("b.toml").display().to_string(), &module),
        None => {
            eprintln!("skipped: LaserScan rows and the rosbags floor (python3 lacks rosbags: pip install rosbags)");
            Binding::parse(TWIST_ONLY, "b.toml", &module)
        }
    }
    .expect("the bench binding binds");

    let mut g = c.benchmark_group("twist");
    g.throughput(Throughput::Elements(1));
    let tw = &binding.sensors[0].codec;
    let payload = twist_payload();
    let v = tw.decode(&payload).expect("Twist decodes");
    assert_eq!(tw.encode(&v).expect("Twist encodes"), payload);
    g.bench_function("decode", |b| b.iter(|| tw.decode(black_box(&payload))));
    g.bench_function("encode", |b| b.iter(|| tw.encode(black_box(&v))));
    g.finish();

    if binding.sensors.len() > 1 {
        let mut g = c.benchmark_group("laserscan_720");
        g.throughput(Throughput::Elements(1));
        let sc = &binding.sensors[1].codec;
        let payload = scan_payload();
        let v = sc.decode(&payload).expect("LaserScan decodes");
        let Some(Value::Agg(_)) = v.first() else {
            panic!("LaserScan is not a record: {v:?}")
        };
        assert_eq!(sc.encode(&v).expect("LaserScan encodes"), payload);
        g.bench_function("decode", |b| b.iter(|| sc.decode(black_box(&payload))));
        g.bench_function("encode", |b| b.iter(|| sc.encode(black_box(&v))));
        g.finish();
        floor(dir.as_deref().expect("share was written"));
    }
}

/// rosbags' own deserialize_cdr and serialize_cdr on the same messages,
/// timed by Python's timeit in this run.
fn floor(dir: &Path) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/rosbags_floor.py");
    std::fs::write(dir.join("twist.cdr"), twist_payload()).expect("temp file");
    std::fs::write(dir.join("scan.cdr"), scan_payload()).expect("temp file");
    match Command::new("python3").arg(script).arg(dir).output() {
        Ok(o) if o.status.success() => {
            print!("{}", String::from_utf8_lossy(&o.stdout));
        }
        Ok(o) => eprintln!(
            "rosbags floor failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => eprintln!("rosbags floor not run: {e}"),
    }
    let _ = std::fs::remove_dir_all(dir);
}

criterion_group!(benches, codec);
criterion_main!(benches);
