//! Issue 33: the detectors' rules of `spec/semantics.md` §2.4, each with a
//! test of its own in the VM's crate (planted mutants of both survived).

use crate::common::{tick_lines, vm_of};
use rpl_bytecode::Value;
use rpl_vm::{Config, TickInputs};

const SRC: &str = "sensor a: int; sensor b: int;
    @DA [a] { log(\"A\"); }
    @DB [b] { log(\"B\"); }
    @DAB [a, b] { log(\"AB\"); }";

/// The log lines of a tick in which the host changed `b` and then `a`.
fn logs_when_both_change() -> Vec<String> {
    let mut vm = vm_of(SRC, Config::default());
    vm.tick(&TickInputs::default())
        .expect("tick 0 runs every detector");
    let inputs = TickInputs {
        sensors: vec![
            (rpl_vm::SensorId(1), Value::Int(5)),
            (rpl_vm::SensorId(0), Value::Int(7)),
        ],
        ..TickInputs::default()
    };
    tick_lines(&mut vm, &inputs)
        .into_iter()
        .filter(|j| j.contains("\"fn\":\"log\""))
        .collect()
}

/// Detectors whose sensors changed run in declaration order, whatever the
/// order the host gave the sensors in.
#[test]
fn detectors_run_in_declaration_order() {
    let logs = logs_when_both_change();
    let text: Vec<&str> = logs
        .iter()
        .map(|l| {
            ["\"AB\"", "\"A\"", "\"B\""]
                .into_iter()
                .find(|k| l.contains(k))
                .unwrap_or("?")
        })
        .collect();
    assert_eq!(text, ["\"A\"", "\"B\"", "\"AB\""], "{logs:?}");
}

/// A detector on two sensors that both changed in one tick runs once.
#[test]
fn a_detector_runs_once_a_tick_however_many_of_its_sensors_changed() {
    let logs = logs_when_both_change();
    assert_eq!(
        logs.iter().filter(|l| l.contains("\"AB\"")).count(),
        1,
        "{logs:?}"
    );
}
