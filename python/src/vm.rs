//! A VM stepped from Python: sensors written from Python values, host
//! functions as Python callables, async calls completed from Python, and
//! the run recorded for `rpl replay`.

use crate::program::Program;
use crate::values::{from_py, to_py};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use rpl::{ExternId, Type, TypeDef, Value};
use rpl_harness::record::Recorder;
use rpl_harness::scenario::{parse_duration, parse_time_of_day};
use std::sync::{Arc, Mutex};

pyo3::create_exception!(
    rpl,
    LinkError,
    pyo3::exceptions::PyException,
    "The program's externs and the host functions given do not match."
);
pyo3::create_exception!(
    rpl,
    HostError,
    pyo3::exceptions::PyException,
    "The VM refused what the host asked (a tick's inputs, a completion)."
);

/// What sync externs returned this tick, in call order: a record needs
/// them to replay the run.
type SyncLog = Arc<Mutex<Vec<(ExternId, Result<Value, String>)>>>;

/// An async extern call the host is to carry out: `ticket` (for
/// `Vm.complete` and `Vm.fail`), `name` (the extern), `args` (Python
/// values), `behaviour` (the one that waits for it).
#[pyclass(frozen, get_all, module = "rpl")]
pub struct AsyncCall {
    pub ticket: u64,
    pub name: String,
    pub args: Py<PyTuple>,
    pub behaviour: String,
}

#[pymethods]
impl AsyncCall {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "AsyncCall(ticket={}, name={:?}, args={}, behaviour={:?})",
            self.ticket,
            self.name,
            self.args
                .bind(py)
                .repr()
                .map_or_else(|_| "?".into(), |r| r.to_string()),
            self.behaviour
        )
    }
}

/// What one tick did: `tick`, `records` (the trace's records, as dicts:
/// the JSONL trace's lines, parsed), `calls` (the `AsyncCall`s started),
/// and the tickets `cancelled`, `paused` and `resumed`. The program's
/// `log(...)` lines are its `call` records of `fn` `"log"` (`rpl.logs`).
#[pyclass(frozen, get_all, module = "rpl")]
pub struct Report {
    pub tick: u64,
    pub records: Py<PyAny>,
    pub calls: Vec<Py<AsyncCall>>,
    pub cancelled: Vec<u64>,
    pub paused: Vec<u64>,
    pub resumed: Vec<u64>,
}

/// Parses JSON lines into Python objects with Python's own `json`.
pub fn json_lines<'py>(py: Python<'py>, lines: &[String]) -> PyResult<Bound<'py, PyAny>> {
    let loads = py.import("json")?.getattr("loads")?;
    let out = pyo3::types::PyList::empty(py);
    for l in lines {
        out.append(loads.call1((l.as_str(),))?)?;
    }
    Ok(out.into_any())
}

/// The text of every `log(...)` line among `records` (trace records as
/// `Report.records` and `Run.records` give them), in order.
#[pyfunction]
pub fn logs(records: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    for r in records.try_iter()? {
        let r = r?;
        let Ok(d) = r.cast::<PyDict>() else {
            return Err(PyTypeError::new_err(
                "logs: a list of trace records (dicts)",
            ));
        };
        let is = |k: &str, v: &str| -> PyResult<bool> {
            Ok(match d.get_item(k)? {
                Some(x) => x.extract::<String>().is_ok_and(|x| x == v),
                None => false,
            })
        };
        if is("kind", "call")? && is("fn", "log")? {
            if let Some(a) = d.get_item("args")? {
                out.push(a.get_item(0)?.extract()?);
            }
        }
    }
    Ok(out)
}

/// A time as microseconds: an int, or a text `rpl` reads (`"10ms"`;
/// `"08:30"` for a time of day).
fn micros(o: &Bound<'_, PyAny>, what: &str, clock: bool) -> PyResult<i64> {
    if let Ok(s) = o.cast::<PyString>() {
        let s: String = s.extract()?;
        let s = s.as_str();
        let v = if clock {
            parse_time_of_day(s)
        } else {
            parse_duration(s)
        };
        return v.ok_or_else(|| {
            PyValueError::new_err(if clock {
                format!("{what}: {s:?} is not a time of day (HH:MM or HH:MM:SS)")
            } else {
                format!("{what}: {s:?} is not a duration (500ms, 2s, 1h10min)")
            })
        });
    }
    o.extract::<i64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: microseconds (int) or a text like \"10ms\""
        ))
    })
}

/// A VM running a `Program`, ticked from Python.
///
/// `externs` maps each sync extern's name to a Python callable taking the
/// RPL arguments as Python values (see the module's conversion table) and
/// returning the result (its return value is checked against the extern's
/// type). A callable that raises, or returns a value of the wrong type,
/// faults the behaviour that called it, with the exception's text; nothing
/// else stops. Async externs need no callable: their calls come back from
/// `tick()` as `AsyncCall`s, completed later with `complete` or `fail`.
///
/// `period` and `start` take microseconds or text (`"10ms"`, `"08:30"`);
/// `limits` takes the keys of a scenario's `[limits]`; `trace` is
/// `"full"` or `"essential"`; `record=True` keeps a record of the run
/// (`recording()`) that `rpl replay` and `rpl.replay` re-run bit for bit.
#[pyclass(unsendable, module = "rpl")]
pub struct Vm {
    vm: rpl::Vm,
    inputs: rpl::TickInputs,
    types: Arc<Vec<TypeDef>>,
    recorder: Option<Recorder<Vec<u8>>>,
    sync_log: SyncLog,
    ticks: u64,
    /// Async calls not yet completed, failed or cancelled: their extern's
    /// return type, to convert the completion's Python value.
    open: std::collections::BTreeMap<u64, Type>,
}

impl Vm {
    fn ty_of_sensor(&self, name: &str) -> PyResult<(rpl::SensorId, Type)> {
        let m = self.vm.module();
        let id = m
            .sensor(name)
            .ok_or_else(|| PyKeyError::new_err(format!("the program has no sensor {name:?}")))?;
        Ok((id, m.sensors[id.ix()].ty))
    }
}

#[pymethods]
impl Vm {
    #[new]
    #[pyo3(signature = (program, externs = None, *, period = None, start = None, seed = 0, limits = None, trace = "full", record = false, allow_missing = false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        program: &Program,
        externs: Option<&Bound<'_, PyDict>>,
        period: Option<&Bound<'_, PyAny>>,
        start: Option<&Bound<'_, PyAny>>,
        seed: u64,
        limits: Option<&Bound<'_, PyDict>>,
        trace: &str,
        record: bool,
        allow_missing: bool,
    ) -> PyResult<Vm> {
        let verified = program.verified.clone();
        let m = verified.module().clone();
        let types = Arc::new(m.types.clone());
        let mut config = rpl::Config::default();
        if let Some(p) = period {
            config.period_us = micros(p, "period", false)?;
            if config.period_us <= 0 {
                return Err(PyValueError::new_err("period: must be positive"));
            }
        }
        if let Some(s) = start {
            config.start_us = micros(s, "start", true)?;
        }
        config.seed = seed;
        config.trace = match trace {
            "full" => rpl::Trace::Full,
            "essential" => rpl::Trace::Essential,
            t => {
                return Err(PyValueError::new_err(format!(
                    "trace: {t:?} is not \"full\" or \"essential\""
                )))
            }
        };
        if let Some(l) = limits {
            for (k, v) in l.iter() {
                let k: String = k.extract()?;
                let n: u64 = v.extract().map_err(|_| {
                    PyTypeError::new_err(format!("limits[{k:?}]: a non-negative int"))
                })?;
                if !config.set_limit(&k, n) {
                    return Err(PyValueError::new_err(format!(
                        "limits: unknown key {k:?} (it takes {})",
                        rpl::Config::LIMIT_KEYS.join(", ")
                    )));
                }
            }
        }
        let sync_log: SyncLog = Arc::default();
        let mut linker = rpl::Linker::new();
        linker.allow_missing = allow_missing;
        let mut given = std::collections::BTreeMap::new();
        if let Some(e) = externs {
            for (k, f) in e.iter() {
                let k: String = k.extract()?;
                if !f.is_callable() {
                    return Err(PyTypeError::new_err(format!(
                        "externs[{k:?}] is not callable"
                    )));
                }
                given.insert(k, f.unbind());
            }
        }
        let mut served = (Vec::new(), Vec::new());
        for (i, d) in m.externs.iter().enumerate() {
            let x = ExternId(i as u32);
            if d.is_async {
                if given.remove(&d.name).is_some() {
                    return Err(LinkError::new_err(format!(
                        "{} is an async extern: its calls come back from tick() as AsyncCall, completed with complete() or fail(), and take no callable",
                        d.name
                    )));
                }
                linker.async_func(&d.name, &d.params, d.ret);
                served.1.push(x);
                continue;
            }
            let Some(f) = given.remove(&d.name) else {
                continue;
            };
            served.0.push(x);
            let (params, ret, name) = (d.params.clone(), d.ret, d.name.clone());
            let types = types.clone();
            // Only a recording VM keeps what the calls returned.
            let log = record.then(|| sync_log.clone());
            let what = format!("the result of {name}");
            linker.func(&d.name, &d.params, d.ret, move |args| {
                let r = Python::attach(|py| {
                    let py_args = args
                        .iter()
                        .zip(&params)
                        .map(|(a, t)| to_py(py, a, *t, &types))
                        .collect::<PyResult<Vec<_>>>()
                        .map_err(|e| e.to_string())?;
                    let out = f
                        .bind(py)
                        .call1(PyTuple::new(py, py_args).map_err(|e| e.to_string())?)
                        .map_err(|e| format!("{name} raised {e}"))?;
                    if ret == Type::Unit {
                        return Ok(Value::Int(0));
                    }
                    from_py(&out, ret, &types, &what).map_err(|e| e.to_string())
                });
                if let Some(Ok(mut l)) = log.as_ref().map(|l| l.lock()) {
                    l.push((x, r.clone()));
                }
                r
            });
        }
        if let Some(extra) = given.keys().next() {
            return Err(LinkError::new_err(format!(
                "the program declares no extern {extra:?}"
            )));
        }
        let vm = rpl::Vm::new(verified, linker, config)
            .map_err(|e| LinkError::new_err(e.to_string()))?;
        let recorder = if record {
            Some(
                Recorder::start_live(Vec::new(), &program.name, vm.config(), &served)
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            )
        } else {
            None
        };
        let _ = py;
        Ok(Vm {
            vm,
            inputs: rpl::TickInputs::default(),
            types,
            recorder,
            sync_log,
            ticks: 0,
            open: std::collections::BTreeMap::new(),
        })
    }

    /// Writes sensor `name` for the next tick (type-checked now).
    fn set(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let (id, t) = self.ty_of_sensor(name)?;
        let v = from_py(value, t, &self.types, &format!("sensor {name}"))?;
        self.inputs.sensors.push((id, v));
        Ok(())
    }

    /// Injects event `name` with `args` in the next tick.
    #[pyo3(signature = (name, *args))]
    fn emit(&mut self, name: &str, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let m = self.vm.module();
        let id = m
            .event(name)
            .ok_or_else(|| PyKeyError::new_err(format!("the program has no event {name:?}")))?;
        let outs = &m.events[id.ix()].outputs;
        if args.len() != outs.len() {
            return Err(PyTypeError::new_err(format!(
                "event {name} takes {} value(s), not {}",
                outs.len(),
                args.len()
            )));
        }
        let vals = args
            .iter()
            .zip(outs)
            .map(|(a, (n, t))| from_py(&a, *t, &self.types, &format!("{name}.{n}")))
            .collect::<PyResult<Vec<_>>>()?;
        self.inputs.events.push((id, vals));
        Ok(())
    }

    /// Completes the async call `ticket` with `value` (of the extern's
    /// return type) in the next tick.
    #[pyo3(signature = (ticket, value = None))]
    fn complete(&mut self, ticket: u64, value: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let ret = self.ticket_type(ticket)?;
        let v = match (ret, value) {
            (Type::Unit, _) => Value::Int(0),
            (t, Some(v)) => from_py(v, t, &self.types, &format!("the result of ticket {ticket}"))?,
            (t, None) => {
                return Err(PyTypeError::new_err(format!(
                    "ticket {ticket}'s extern returns a {}: complete(ticket, value)",
                    rpl_bytecode::type_name(&self.types, t)
                )))
            }
        };
        self.open.remove(&ticket);
        self.inputs.completions.push((ticket, Ok(v)));
        Ok(())
    }

    /// Fails the async call `ticket` with `message` in the next tick: the
    /// behaviour that waits for it faults with that message.
    fn fail(&mut self, ticket: u64, message: &str) -> PyResult<()> {
        self.ticket_type(ticket)?;
        self.open.remove(&ticket);
        self.inputs
            .completions
            .push((ticket, Err(message.to_owned())));
        Ok(())
    }

    /// Runs one tick on the inputs given since the last.
    ///
    /// Raises `HostError` if the VM refuses them (nothing of the tick is
    /// then applied, and the inputs are dropped).
    fn tick(&mut self, py: Python<'_>) -> PyResult<Report> {
        if let Ok(mut l) = self.sync_log.lock() {
            l.clear();
        }
        let inputs = std::mem::take(&mut self.inputs);
        if let Err(e) = self.vm.tick(&inputs) {
            return Err(HostError::new_err(e.to_string()));
        }
        let report = self.vm.last_report();
        let m = self.vm.module();
        let lines: Vec<String> = report.records.iter().map(|r| r.to_json(m)).collect();
        let mut calls = Vec::with_capacity(report.async_calls.len());
        for c in report.async_calls {
            let d = &m.externs[c.ext.ix()];
            self.open.insert(c.ticket, d.ret);
            let args = c
                .args
                .iter()
                .zip(&d.params)
                .map(|(a, t)| to_py(py, a, *t, &self.types))
                .collect::<PyResult<Vec<_>>>()?;
            calls.push(Py::new(
                py,
                AsyncCall {
                    ticket: c.ticket,
                    name: d.name.clone(),
                    args: PyTuple::new(py, args)?.unbind(),
                    behaviour: m.slot_name(c.behaviour.0).into_owned(),
                },
            )?);
        }
        for t in report.cancelled {
            self.open.remove(t);
        }
        let out = Report {
            tick: report.tick,
            records: json_lines(py, &lines)?.unbind(),
            calls,
            cancelled: report.cancelled.to_vec(),
            paused: report.paused.to_vec(),
            resumed: report.resumed.to_vec(),
        };
        self.ticks = report.tick + 1;
        if let Some(rec) = &mut self.recorder {
            let sync = self.sync_log.lock().map(|l| l.clone()).unwrap_or_default();
            rec.tick_of(&self.vm, &inputs, &sync)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        }
        Ok(out)
    }

    /// The value of global `name` (a Python value by its RPL type).
    fn global_(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        let m = self.vm.module();
        let id = m
            .global(name)
            .ok_or_else(|| PyKeyError::new_err(format!("the program has no global {name:?}")))?;
        let v = self
            .vm
            .global(id)
            .ok_or_else(|| PyKeyError::new_err(format!("global {name:?} has no value")))?;
        to_py(py, v, m.globals[id.ix()].ty, &self.types)
    }

    /// The value sensor `name` holds (as of the last tick).
    fn sensor(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        let (id, t) = self.ty_of_sensor(name)?;
        let v = self
            .vm
            .sensor_value(id)
            .ok_or_else(|| PyKeyError::new_err(format!("sensor {name:?} has no value")))?;
        to_py(py, v, t, &self.types)
    }

    /// The state of behaviour `name` (or instance `Go#3`), as the trace
    /// names it: `"inactive"`, `"running"`, `"waiting"`, `"suspended"`,
    /// `"preempted"`, `"finished"`, `"quit"` or `"faulted"`.
    fn state(&self, name: &str) -> PyResult<&'static str> {
        let b = self
            .vm
            .behaviour(name)
            .map_err(|e| PyKeyError::new_err(e.to_string()))?;
        Ok(self.vm.state_of(b).name())
    }

    /// The tick the next `tick()` runs.
    #[getter]
    fn tick_number(&self) -> u64 {
        self.vm.tick_number()
    }

    /// The first tick at which the VM has work of its own (a timer, a
    /// wake); a host with no inputs may skip to it with `advance_to`.
    fn next_due_tick(&self) -> u64 {
        self.vm.next_due_tick()
    }

    /// Skips idle ticks up to `tick` (never past the next due one);
    /// returns the tick the VM is at. Refused while inputs are staged.
    fn advance_to(&mut self, tick: u64) -> PyResult<u64> {
        if !self.inputs.is_empty() {
            return Err(HostError::new_err(
                "advance_to: inputs are staged for the next tick; tick() first",
            ));
        }
        let from = self.vm.tick_number();
        let to = self.vm.advance_to(tick);
        if let Some(rec) = &mut self.recorder {
            rec.idle(from, to)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        }
        self.ticks = to;
        Ok(to)
    }

    /// The record of the run so far (the `.rplrec` text), for a VM made
    /// with `record=True`. The run goes on; a later call gives more.
    fn recording(&self) -> PyResult<String> {
        let Some(rec) = &self.recorder else {
            return Err(HostError::new_err("this VM was not made with record=True"));
        };
        let mut text = String::from_utf8_lossy(rec_bytes(rec)).into_owned();
        text.push_str(&rpl_harness::record::live_end_line(
            self.ticks,
            rec.records(),
            0,
        ));
        text.push('\n');
        Ok(text)
    }
}

fn rec_bytes(rec: &Recorder<Vec<u8>>) -> &[u8] {
    rec.get_ref()
}

impl Vm {
    /// The return type of the call `ticket` is for, while it is open.
    fn ticket_type(&self, ticket: u64) -> PyResult<Type> {
        self.open.get(&ticket).copied().ok_or_else(|| {
            HostError::new_err(if self.vm.ticket_issued(ticket) {
                format!("ticket {ticket} is no longer open (completed, failed or cancelled)")
            } else {
                format!("no async call has ticket {ticket}")
            })
        })
    }
}
