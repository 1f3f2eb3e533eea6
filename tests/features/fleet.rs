//! The fleet example end to end (docs/ros2.md): the plant in this
//! process, the carer and the helper as two live `rpl` runs over plain
//! zenoh on loopback. The carer's battery is too low, so it calls the
//! helper, who walks to the room; both records replay offline.

use crate::process::{free_port, root};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn robot(name: &str, port: u16, dir: &Path) -> Child {
    let bind = dir.join(format!("{name}.bind.toml"));
    let text =
        std::fs::read_to_string(root().join(format!("examples/fleet/robots/{name}.bind.toml")))
            .unwrap();
    std::fs::write(&bind, text.replace("7448", &port.to_string())).unwrap();
    Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args([
            "run",
            &format!("examples/fleet/robots/{name}.rpl"),
            "--quiet",
            "--live",
        ])
        .arg(&bind)
        .arg("--record")
        .arg(dir.join(format!("{name}.rec.jsonl")))
        .current_dir(root())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn stop(child: Child) -> String {
    let _ = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    err
}

#[test]
fn the_carer_calls_the_helper_across_robots() {
    let _turn = crate::turn_read();
    let port = free_port();
    let dir = crate::process::dir("fleet", "robots");
    let plant = rpl_fleet::Plant::start(&format!("tcp/127.0.0.1:{port}")).unwrap();
    // The helper first: a call for help published before its subscriber
    // is up would reach nobody (zenoh keeps no history by default).
    let mut helper = Reaper(Some(robot("helper", port, &dir)));
    let helper_err = std::io::BufReader::new(helper.0.as_mut().unwrap().stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    let lines = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut all = String::new();
        for l in helper_err.lines().map_while(Result::ok) {
            if l.starts_with("live:") {
                let _ = tx.send(());
            }
            all.push_str(&l);
            all.push('\n');
        }
        all
    });
    rx.recv_timeout(Duration::from_secs(20))
        .expect("the helper goes live");
    std::thread::sleep(Duration::from_millis(500));
    let mut carer = Reaper(Some(robot("carer", port, &dir)));
    let t = Instant::now();
    while !plant
        .said()
        .iter()
        .any(|l| l == "helper: arrived in room 3")
    {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the helper never arrived: {:?}",
            plant.said()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let said = plant.said();
    assert!(
        said.contains(&"carer: battery low, asking the helper to go to room 3".to_owned()),
        "{said:?}"
    );
    assert!(
        said.contains(&"helper: on my way to room 3".to_owned()),
        "{said:?}"
    );
    stop(helper.0.take().unwrap());
    stop(carer.0.take().unwrap());
    let helper_err = lines.join().unwrap();
    plant.stop();
    assert!(helper_err.contains("1 calls (1 replied"), "{helper_err}");
    for name in ["carer", "helper"] {
        let out = Command::new(env!("CARGO_BIN_EXE_rpl"))
            .arg("replay")
            .arg(dir.join(format!("{name}.rec.jsonl")))
            .current_dir(root())
            .output()
            .unwrap();
        let msg = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success() && msg.contains("replay identical"),
            "{name}: {msg}"
        );
    }
}

/// Kills a child that a failed test leaves running (it would hold the
/// test harness's output open).
pub struct Reaper(pub Option<Child>);

impl Drop for Reaper {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
