//! The C example controller and the C++ smoke test, compiled with the
//! system's `cc` and `c++` against `rpl.h` and the static library, run, and
//! their output checked.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `librpl_c.a`, built for these tests. Cargo builds only the rlib of a
/// library its tests link, so the static library is built here, with a
/// target directory of its own (the test run holds the main one's lock).
fn static_lib() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| build_lib("c-abi", &[])).clone()
}

/// The bytecode-only `librpl_c.a` (no compiler inside).
fn bytecode_lib() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| build_lib("c-abi-bytecode", &["--no-default-features"]))
        .clone()
}

fn build_lib(target: &str, flags: &[&str]) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("target").join(target);
    let status = Command::new(env!("CARGO"))
        .args(["build", "--quiet", "-p", "rpl-capi", "--lib"])
        .args(flags)
        .arg("--target-dir")
        .arg(&dir)
        .current_dir(&root)
        .status()
        .expect("cargo runs");
    assert!(status.success(), "building librpl_c.a ({target}) failed");
    let lib = dir.join("debug").join("librpl_c.a");
    assert!(lib.exists(), "{} not built", lib.display());
    lib
}

/// Where the test programs go.
fn out_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent().expect("target/<profile>/deps").to_path_buf()
}

fn build_and_run(compiler: &str, source: &str, out: &str) -> (i32, String, String) {
    build_and_run_with(&static_lib(), compiler, source, out, &[])
}

fn build_and_run_with(
    lib: &Path,
    compiler: &str,
    source: &str,
    out: &str,
    args: &[&Path],
) -> (i32, String, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exe = out_dir().join(out);
    let status = Command::new(compiler)
        .args(["-Wall", "-Wextra", "-Werror"])
        .arg(root.join(source))
        .arg("-I")
        .arg(root.join("capi/include"))
        .arg(lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .status()
        .unwrap_or_else(|e| panic!("cannot run `{compiler}`: {e}"));
    assert!(status.success(), "{compiler} failed on {source}");
    let run = Command::new(&exe).args(args).output().expect("runs");
    (
        run.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&run.stdout).into_owned(),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

#[test]
fn the_c_controller_cruises_docks_charges_and_cruises_again() {
    let (code, out, err) = build_and_run("cc", "examples/c/controller.c", "rpl_c_controller");
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    assert!(out.starts_with("typo.rpl:2:"), "{out}");
    assert!(
        out.lines().next().is_some_and(|l| l.contains(" error E")),
        "{out}"
    );
    assert!(out.contains(r#""event":"Low""#), "{out}");
    assert!(
        out.contains(r#""to":"preempted","reason":"preempted by Low""#),
        "{out}"
    );
    assert!(
        out.ends_with(
            "speed 0.8 after 34 drive calls, 1 stop; docked: yes; charged: yes\n\
             cruise waiting, charge finished; $Fly: host error\n"
        ),
        "{out}"
    );
}

#[test]
fn the_header_compiles_as_cpp_and_the_calls_run() {
    let (code, out, err) = build_and_run("c++", "examples/c/smoke.cpp", "rpl_cpp_smoke");
    assert_eq!((code, out.as_str()), (0, "ok\n"), "{err}");
}

#[test]
fn the_bytecode_only_library_loads_bytecode_and_refuses_source() {
    let src = "var ticks: int = 0; @T every 100ms; #@T { ticks += 1; }";
    let module = rpl_compiler::compile(src, "count.rpl")
        .expect("compiles")
        .module;
    let file = out_dir().join("count.rplc");
    std::fs::write(&file, rpl_bytecode::encode(&module)).expect("written");
    let (code, out, err) = build_and_run_with(
        &bytecode_lib(),
        "cc",
        "examples/c/bytecode_only.c",
        "rpl_c_bytecode_only",
        &[&file],
    );
    assert_eq!(code, 0, "stdout:\n{out}\nstderr:\n{err}");
    assert!(
        out.starts_with("source: compile error (this library was built without the compiler"),
        "{out}"
    );
    // `every 100ms` fires at 100 ms, 200 ms, …, 1.9 s of the 200 ticks.
    assert!(out.contains("ticks = 19 (ok)"), "{out}");
}

#[test]
fn the_five_minute_c_program_of_the_docs_runs_as_written() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let doc = std::fs::read_to_string(root.join("docs/embedding-c.md")).expect("the page");
    let code = doc
        .split("```c\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("a C block");
    let file = out_dir().join("five_minutes.c");
    std::fs::write(&file, code).expect("written");
    let (status, out, err) = build_and_run("cc", file.to_str().expect("a path"), "rpl_c_five");
    assert_eq!(status, 0, "stdout:\n{out}\nstderr:\n{err}");
    assert_eq!(out, "beeps 2 (host saw 2), $Warn waiting\n");
}
