//! The Python package's tests (`python/tests`, pytest) against the wheel
//! installed from this tree. `.ci/run` builds the wheel with maturin,
//! installs it and sets `RPL_REQUIRE_PYTHON=1`, so there a missing `rpl`
//! or `pytest` module fails this test; elsewhere it skips, saying why.
//! The tests get this build's `rpl` binary as `RPL_BIN` for the interop
//! checks (the CLI's trace and `rpl replay` against the package's).

use std::process::{Command, Stdio};

#[test]
fn the_python_package_passes_its_tests() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let have = Command::new("python3")
        .args(["-c", "import rpl, pytest; rpl.Vm"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os("RPL_REQUIRE_PYTHON").is_none(),
            "RPL_REQUIRE_PYTHON is set but python3 cannot import rpl and pytest"
        );
        eprintln!("skipped: python3 cannot import rpl and pytest (maturin build -m python/Cargo.toml, then pip install the wheel and pytest)");
        return;
    }
    let out = Command::new("python3")
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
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
    // A run that collected nothing would pass too.
    let passed: usize = text
        .lines()
        .filter_map(|l| l.split(" passed").next()?.rsplit(' ').next()?.parse().ok())
        .next()
        .unwrap_or(0);
    assert!(passed >= 20, "only {passed} Python tests passed:\n{text}");
}
