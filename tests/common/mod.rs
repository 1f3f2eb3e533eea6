//! Helpers shared by the end-to-end tests of the `rpl` binary.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs the binary from the repository root, without colour.
pub fn rpl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("run rpl")
}

/// Asserts that the run exited with `code`, showing its stderr if not;
/// returns the stderr.
pub fn exited(o: &Output, code: i32) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{err}");
    err
}

/// Asserts that the run succeeded ([`exited`] with 0); returns its stdout.
pub fn succeeded(o: &Output) -> String {
    exited(o, 0);
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A path in this test's own temporary directory. The tests of many files
/// share one process (`tests/cli/main.rs`), so the folder is the process's
/// and, inside it, the test's: libtest names each test's thread after it.
pub fn tmp(name: &str) -> PathBuf {
    let test = std::thread::current()
        .name()
        .unwrap_or("main")
        .replace("::", "-");
    let d = std::env::temp_dir()
        .join(format!("rpl-test-{}", std::process::id()))
        .join(test);
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

/// Writes `program` and `scenario` as `NAME.rpl` and `NAME.toml` in a
/// directory of their own under [`tmp`]; returns their paths.
pub fn program_files(name: &str, program: &str, scenario: &str) -> (PathBuf, PathBuf) {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).expect("dir");
    let (prog, sc) = (
        dir.join(format!("{name}.rpl")),
        dir.join(format!("{name}.toml")),
    );
    std::fs::write(&prog, program).expect("write the program");
    std::fs::write(&sc, scenario).expect("write the scenario");
    (prog, sc)
}

/// Writes `program` and `scenario` ([`program_files`]) and runs
/// `rpl run PROGRAM --scenario SCENARIO` with `extra` flags.
pub fn run_on(name: &str, program: &str, scenario: &str, extra: &[&str]) -> Output {
    let (prog, sc) = program_files(name, program, scenario);
    let mut args = vec![
        "run",
        prog.to_str().expect("utf-8"),
        "--scenario",
        sc.to_str().expect("utf-8"),
    ];
    args.extend_from_slice(extra);
    rpl(&args)
}

/// [`run_on`] with `--trace NAME.jsonl` after `extra`: the run's output
/// and its JSONL trace (empty if it wrote none).
pub fn run_traced(name: &str, program: &str, scenario: &str, extra: &[&str]) -> (Output, String) {
    let trace = tmp(&format!("{name}.jsonl"));
    let mut args = extra.to_vec();
    args.extend(["--trace", trace.to_str().expect("utf-8")]);
    let o = run_on(name, program, scenario, &args);
    (o, std::fs::read_to_string(&trace).unwrap_or_default())
}

/// Writes `text` to [`tmp`]`(name)`; returns the path.
pub fn written(name: &str, text: &str) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    p
}

/// `rpl run ARGS --record NAME`, which must succeed: the record's path
/// and text.
pub fn recorded(name: &str, args: &[&str]) -> (PathBuf, String) {
    let rec = tmp(name);
    let mut a = vec!["run"];
    a.extend_from_slice(args);
    a.extend(["--record", rec.to_str().expect("utf-8")]);
    succeeded(&rpl(&a));
    let text = std::fs::read_to_string(&rec).expect("the record");
    (rec, text)
}

/// Asserts that `rpl replay RECORD` succeeds, saying `replay identical`;
/// returns its stderr.
pub fn replays(record: &std::path::Path) -> String {
    let err = exited(&rpl(&["replay", record.to_str().expect("utf-8")]), 0);
    assert!(err.contains("replay identical"), "{err}");
    err
}

/// Runs pytest on `dir` (from the repository's root) with this build's
/// `rpl` as `RPL_BIN`, after checking that python3 can import `modules`:
/// `.ci/run` sets `RPL_REQUIRE_PYTHON=1`, so there a missing module fails;
/// elsewhere the test skips, saying why. Returns how many tests passed
/// (`None`: skipped); a failure panics with pytest's output.
#[allow(dead_code)]
pub fn pytest(dir: &str, modules: &str, check: &str) -> Option<usize> {
    use std::process::{Command, Stdio};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let have = Command::new("python3")
        .args(["-c", &format!("import {modules}; {check}")])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os("RPL_REQUIRE_PYTHON").is_none(),
            "RPL_REQUIRE_PYTHON is set but python3 cannot import {modules}"
        );
        eprintln!("skipped: python3 cannot import {modules}");
        return None;
    }
    let out = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", dir])
        .env("RPL_BIN", env!("CARGO_BIN_EXE_rpl"))
        .current_dir(root)
        .output()
        .expect("python3 runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "pytest failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A run that collected nothing would pass too: the count is the
    // caller's to check.
    Some(
        text.lines()
            .filter_map(|l| l.split(" passed").next()?.rsplit(' ').next()?.parse().ok())
            .next()
            .unwrap_or(0),
    )
}
