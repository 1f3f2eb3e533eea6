//! A program run on a scenario, as `rpl run` runs it, and a record
//! replayed, as `rpl replay` does.

use crate::program::Program;
use crate::vm::json_lines;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rpl_harness::record::{Record, Recorder, ReplayError};
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;

pyo3::create_exception!(
    rpl,
    ScenarioError,
    pyo3::exceptions::PyException,
    "The scenario file is not what the format says (the message names the line and key)."
);
pyo3::create_exception!(
    rpl,
    ReplayDiverged,
    pyo3::exceptions::PyException,
    "A replay's trace differs from the record's: `tick`, `index`, `recorded` and `replayed` say where and how."
);

/// A finished scenario run: `records` (every trace record, as dicts, in
/// the order of the JSONL trace), `ticks` (how many ran), `recording` (the `.rplrec` text, with
/// `record=True`; otherwise `None`).
#[pyclass(frozen, get_all, module = "rpl")]
pub struct Run {
    pub records: Py<PyAny>,
    pub ticks: u64,
    pub recording: Option<String>,
}

fn play(
    py: Python<'_>,
    program: &Program,
    scenario: Scenario,
    ticks: Option<u64>,
    record: bool,
) -> PyResult<Run> {
    let mut runner = Runner::new(program.verified.clone(), scenario, rpl::Config::default())
        .map_err(|e| crate::vm::LinkError::new_err(e.to_string()))?;
    if let Some(n) = ticks {
        runner.set_ticks(n);
    }
    let io = |e: std::io::Error| PyRuntimeError::new_err(e.to_string());
    let mut rec = if record {
        Some(Recorder::start(Vec::new(), &program.name, &runner).map_err(io)?)
    } else {
        None
    };
    let total = runner.ticks();
    let module = runner.vm.module().clone();
    let mut lines = Vec::new();
    loop {
        // Idle ticks are jumped over, as `rpl run` does: the same trace.
        let from = runner.vm.tick_number();
        let at = runner.advance_to(total);
        if let Some(r) = &mut rec {
            r.idle(from, at).map_err(io)?;
        }
        if at >= total {
            break;
        }
        runner.step();
        if let Some(r) = &mut rec {
            r.tick(&runner).map_err(io)?;
        }
        lines.extend(
            runner
                .vm
                .last_report()
                .records
                .iter()
                .map(|r| r.to_json(&module)),
        );
    }
    if let Some(e) = runner.errors.first() {
        return Err(PyRuntimeError::new_err(format!(
            "the VM refused the scenario's inputs: {e}"
        )));
    }
    let recording = match rec {
        Some(r) => Some(String::from_utf8_lossy(&r.finish(total).map_err(io)?).into_owned()),
        None => None,
    };
    Ok(Run {
        records: json_lines(py, &lines)?.unbind(),
        ticks: total,
        recording,
    })
}

/// Runs `program` on the scenario `scenario` (TOML text, named `name` in
/// messages), as `rpl run` does, and gives its trace.
///
/// `ticks` runs that many instead of the scenario's length; `record=True`
/// also gives the run's record (`Run.recording`).
#[pyfunction]
#[pyo3(signature = (program, scenario, *, name = "scenario.toml", ticks = None, record = false))]
pub fn run(
    py: Python<'_>,
    program: &Program,
    scenario: &str,
    name: &str,
    ticks: Option<u64>,
    record: bool,
) -> PyResult<Run> {
    let sc = Scenario::parse(scenario, name, program.verified.module())
        .map_err(|e| ScenarioError::new_err(e.to_string()))?;
    play(py, program, sc, ticks, record)
}

/// `run` on the scenario file at `path`.
#[pyfunction]
#[pyo3(signature = (program, path, *, ticks = None, record = false))]
pub fn run_file(
    py: Python<'_>,
    program: &Program,
    path: std::path::PathBuf,
    ticks: Option<u64>,
    record: bool,
) -> PyResult<Run> {
    let name = path.display().to_string();
    let text =
        std::fs::read_to_string(&path).map_err(|e| PyOSError::new_err(format!("{name}: {e}")))?;
    run(py, program, &text, &name, ticks, record)
}

/// Re-runs the record `recording` (the `.rplrec` text) on `program` and
/// compares the traces record by record. Returns `(ticks, records)`
/// replayed when they are identical.
///
/// Raises `ValueError` for a text that is not a record, `LinkError` for a
/// program that does not link as it did, and `ReplayDiverged` at the first
/// difference.
#[pyfunction]
pub fn replay(py: Python<'_>, program: &Program, recording: &str) -> PyResult<(u64, usize)> {
    let rec = Record::parse(recording)
        .map_err(|e| PyValueError::new_err(format!("not a record: {e}")))?;
    match rec.replay(program.verified.clone()) {
        Ok(r) => Ok(r),
        Err(ReplayError::Format(line, m)) => {
            Err(PyValueError::new_err(format!("line {line}: {m}")))
        }
        Err(ReplayError::Link(m)) => Err(crate::vm::LinkError::new_err(m)),
        Err(e) => {
            let err = ReplayDiverged::new_err(e.to_string());
            if let ReplayError::Diverged {
                tick,
                index,
                recorded,
                replayed,
            } = e
            {
                let v = err.value(py);
                v.setattr("tick", tick)?;
                v.setattr("index", index)?;
                v.setattr("recorded", recorded)?;
                v.setattr("replayed", replayed)?;
            }
            Err(err)
        }
    }
}
