//! `rpl debug` driven by an independent DAP client (`tests/dap/dap.py`,
//! written from the protocol's specification) under pytest: the case
//! study's break, step into, read and step back, breakpoints in an
//! imported file, a reverse continue across a preemption, another thread
//! stepped, conditions, ticks, records and misuse.

#[test]
fn a_dap_client_debugs_the_case_study_and_the_patrol() {
    if let Some(passed) = crate::common::pytest("tests/dap", "pytest", "") {
        assert_eq!(passed, 6, "not every DAP test ran");
    }
}
