//! The Python package's tests (`python/tests`, pytest) against the wheel
//! installed from this tree. `.ci/run` builds the wheel with maturin,
//! installs it and sets `RPL_REQUIRE_PYTHON=1`, so there a missing `rpl`
//! or `pytest` module fails this test; elsewhere it skips, saying why.
//! The tests get this build's `rpl` binary as `RPL_BIN` for the interop
//! checks (the CLI's trace and `rpl replay` against the package's).

#[test]
fn the_python_package_passes_its_tests() {
    if let Some(passed) = crate::common::pytest("python/tests", "rpl, pytest", "rpl.Vm") {
        assert!(passed >= 20, "only {passed} Python tests passed");
    }
}
