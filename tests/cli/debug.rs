//! `rpl debug` driven by an independent DAP client (`tests/dap/dap.py`,
//! written from the protocol's specification) under pytest: the case
//! study's break, step into, read and step back, breakpoints in an
//! imported file, a reverse continue across a preemption, conditions,
//! ticks, records and misuse. `.ci/run` sets `RPL_REQUIRE_PYTHON=1`, so
//! there a missing `pytest` fails this test; elsewhere it skips.

use std::process::{Command, Stdio};

#[test]
fn a_dap_client_debugs_the_case_study_and_the_patrol() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let have = Command::new("python3")
        .args(["-c", "import pytest"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os("RPL_REQUIRE_PYTHON").is_none(),
            "RPL_REQUIRE_PYTHON is set but python3 cannot import pytest"
        );
        eprintln!("skipped: python3 cannot import pytest");
        return;
    }
    let out = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/dap"])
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
    assert!(text.contains("5 passed"), "not every DAP test ran:\n{text}");
}
