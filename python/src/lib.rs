//! RPL for Python (`import rpl`): compile programs, run them on
//! scenarios, and step a VM from Python with sensors, events, host
//! functions and async calls of Python's own. `docs/python.md` is the
//! five-minute guide; `python/tests/` are its tests.
#![forbid(unsafe_code)]

use pyo3::prelude::*;

mod program;
mod scenario;
mod values;
mod vm;

/// The module `rpl`.
#[pymodule]
#[pyo3(name = "rpl")]
fn rpl_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(program::compile, m)?)?;
    m.add_function(wrap_pyfunction!(program::compile_file, m)?)?;
    m.add_function(wrap_pyfunction!(program::check, m)?)?;
    m.add_function(wrap_pyfunction!(program::load, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::run, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::run_file, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::replay, m)?)?;
    m.add_function(wrap_pyfunction!(vm::logs, m)?)?;
    m.add_class::<program::Program>()?;
    m.add_class::<program::Diagnostic>()?;
    m.add_class::<vm::Vm>()?;
    m.add_class::<vm::Report>()?;
    m.add_class::<vm::AsyncCall>()?;
    m.add_class::<scenario::Run>()?;
    m.add("CompileError", py.get_type::<program::CompileError>())?;
    m.add("LoadError", py.get_type::<program::LoadError>())?;
    m.add("LinkError", py.get_type::<vm::LinkError>())?;
    m.add("HostError", py.get_type::<vm::HostError>())?;
    m.add("ScenarioError", py.get_type::<scenario::ScenarioError>())?;
    m.add("ReplayDiverged", py.get_type::<scenario::ReplayDiverged>())?;
    Ok(())
}
