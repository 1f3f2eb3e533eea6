//! What the tests of this binary share about child processes: the
//! repository root, a free loopback port, a fresh folder, a child killed
//! when its test ends, a Python peer that says `ready`, a live run's
//! command line, and the check that a record replays.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Lines};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A TCP port on 127.0.0.1 that nothing listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// An empty folder of this process's, `rpl-<area>-<name>-<pid>`.
pub fn dir(area: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rpl-{area}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("a temporary folder");
    d
}

/// Kills a child process when the test ends, passed or not.
pub struct Reap(pub Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Reap {
    /// Waits for the child to exit; its status and its stderr (piped).
    pub fn finish(&mut self) -> (std::process::ExitStatus, String) {
        let status = self.0.wait().expect("the child exits");
        let mut err = String::new();
        if let Some(mut e) = self.0.stderr.take() {
            std::io::Read::read_to_string(&mut e, &mut err).expect("its stderr reads");
        }
        (status, err)
    }
}

/// Sends SIGINT, as Ctrl-C does.
pub fn sigint(child: &Child) {
    let ok = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "SIGINT delivered");
}

/// A Python script under `tests/py` that has said `ready` on its stdout.
pub struct Peer {
    /// Its stdin (a peer that waits for it to close, or for a line).
    pub stdin: ChildStdin,
    /// Its stdout after `ready`.
    pub lines: Lines<BufReader<ChildStdout>>,
    _child: Reap,
}

impl Peer {
    pub fn start(script: &str, args: &[&str]) -> Peer {
        let mut child = Command::new("python3")
            .arg(root().join("tests/py").join(script))
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("python3 starts");
        let stdin = child.stdin.take().expect("piped stdin");
        let mut lines = BufReader::new(child.stdout.take().expect("piped stdout")).lines();
        assert_eq!(
            lines.next().and_then(Result::ok).as_deref(),
            Some("ready"),
            "{script} starts"
        );
        Peer {
            stdin,
            lines,
            _child: Reap(child),
        }
    }

    /// Its next line of output.
    pub fn report(&mut self) -> String {
        self.lines
            .next()
            .and_then(Result::ok)
            .expect("the peer reports")
    }
}

/// `rpl run d/NAME.rpl FLAGS --live d/NAME.bind.toml --trace d/NAME.jsonl`,
/// and `--record d/NAME.rec.jsonl` when `record`.
pub fn live_run(d: &Path, name: &str, flags: &[&str], record: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rpl"));
    c.arg("run")
        .arg(d.join(format!("{name}.rpl")))
        .args(flags)
        .arg("--live")
        .arg(d.join(format!("{name}.bind.toml")))
        .arg("--trace")
        .arg(d.join(format!("{name}.jsonl")));
    if record {
        c.arg("--record").arg(d.join(format!("{name}.rec.jsonl")));
    }
    c
}

/// Writes `d/NAME.rpl` and `d/NAME.bind.toml`.
pub fn write_live(d: &Path, name: &str, program: &str, binding: &str) {
    std::fs::write(d.join(format!("{name}.rpl")), program).expect("write the program");
    std::fs::write(d.join(format!("{name}.bind.toml")), binding).expect("write the binding");
}

/// `rpl replay` of a live record re-runs it offline, identical.
pub fn assert_replays(record: &Path) {
    let replay = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .arg("replay")
        .arg(record)
        .output()
        .expect("rpl replay runs");
    let msg = String::from_utf8_lossy(&replay.stderr);
    assert!(
        replay.status.success() && msg.contains("replay identical"),
        "{msg}"
    );
}

/// Asserts that each goal status in `statuses` is in the trace `t`.
pub fn assert_goals_traced(t: &str, statuses: &[&str]) {
    for goal in statuses {
        assert!(
            t.contains(&format!(r#""goal":"{goal}""#)),
            "{goal} is traced:\n{t}"
        );
    }
}

/// Stops a run as Ctrl-C does and waits for it, at most 20 s.
pub fn interrupt(child: &mut Child) {
    sigint(child);
    let t = std::time::Instant::now();
    while child.try_wait().expect("the run's status").is_none() {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(20),
            "rpl stops on SIGINT"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Runs `c` to its end like `Command::output`, but kills it and fails the
/// test if it has not ended within `secs` (a peer that never finds its
/// far side must not hang the suite).
pub fn output_within(c: &mut Command, secs: u64, what: &str) -> std::process::Output {
    let mut child = Reap(
        c.stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the command starts"),
    );
    let t = std::time::Instant::now();
    while child.0.try_wait().expect("its status").is_none() {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(secs),
            "{what} did not end within {secs} s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let (mut out, mut err) = (Vec::new(), Vec::new());
    if let Some(mut o) = child.0.stdout.take() {
        std::io::Read::read_to_end(&mut o, &mut out).expect("its stdout reads");
    }
    if let Some(mut e) = child.0.stderr.take() {
        std::io::Read::read_to_end(&mut e, &mut err).expect("its stderr reads");
    }
    std::process::Output {
        status: child.0.wait().expect("its status"),
        stdout: out,
        stderr: err,
    }
}
