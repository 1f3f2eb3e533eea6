//! Programs: compiled from source (a text or a file with its imports) or
//! loaded from bytecode, always verified; diagnostics as objects.

use codespan_reporting::term::termcolor::{NoColor, WriteColor};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rpl::compiler::sources::{ReadError, Sources};
use rpl::{Diagnostic as Diag, Severity};

pyo3::create_exception!(
    rpl,
    CompileError,
    pyo3::exceptions::PyException,
    "The source has errors: `diagnostics` lists them (and the warnings), `str()` renders them."
);
pyo3::create_exception!(
    rpl,
    LoadError,
    pyo3::exceptions::PyException,
    "The bytecode does not decode, or the verifier refused it."
);

/// One diagnostic of the compiler: `code` (`"E0200"`), `severity`
/// (`"error"` or `"warning"`), where (`file`, 1-based `line` and
/// `column`, in characters), `message`, `help` (or `None`), `notes`, and
/// `rendered`, the text `rpl check` prints for it.
#[pyclass(frozen, get_all, skip_from_py_object, module = "rpl")]
#[derive(Clone)]
pub struct Diagnostic {
    pub code: String,
    pub severity: &'static str,
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
    pub help: Option<String>,
    pub notes: Vec<String>,
    pub rendered: String,
}

#[pymethods]
impl Diagnostic {
    fn __repr__(&self) -> String {
        format!(
            "Diagnostic({}:{}:{}: {} [{}] {})",
            self.file, self.line, self.column, self.severity, self.code, self.message
        )
    }

    fn __str__(&self) -> String {
        self.rendered.clone()
    }
}

fn diagnostics(sources: &Sources, diags: &[Diag]) -> Vec<Diagnostic> {
    diags
        .iter()
        .map(|d| {
            let (file, line, column) = sources.place(d.span);
            let mut out = NoColor::new(Vec::new());
            let _ = sources.render(std::slice::from_ref(d), &mut out as &mut dyn WriteColor);
            Diagnostic {
                code: d.code.as_str().to_owned(),
                severity: match d.severity() {
                    Severity::Error => "error",
                    Severity::Warning => "warning",
                },
                file,
                line,
                column,
                message: d.message.clone(),
                help: d.help.clone(),
                notes: d.notes.clone(),
                rendered: String::from_utf8_lossy(&out.into_inner()).into_owned(),
            }
        })
        .collect()
}

/// A verified program, ready to run: made by `compile`, `compile_file` or
/// `load`. It can be run many times, each run on its own `Vm`.
#[pyclass(frozen, module = "rpl")]
pub struct Program {
    pub verified: rpl::Verified,
    /// The compiler's warnings (empty for a loaded program).
    #[pyo3(get)]
    pub warnings: Vec<Diagnostic>,
    /// The name messages and records give the program.
    #[pyo3(get)]
    pub name: String,
}

#[pymethods]
impl Program {
    /// The bytecode (`.rplc`), for `rpl.load` or `rpl run`.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &rpl::encode(self.verified.module()))
    }

    /// Sensor names and RPL types, in declaration order.
    #[getter]
    fn sensors(&self) -> Vec<(String, String)> {
        let m = self.verified.module();
        m.sensors
            .iter()
            .map(|s| (s.name.clone(), rpl_bytecode::type_name(&m.types, s.ty)))
            .collect()
    }

    /// Event names.
    #[getter]
    fn events(&self) -> Vec<String> {
        self.verified
            .module()
            .events
            .iter()
            .map(|e| e.name.clone())
            .collect()
    }

    /// Externs as `(name, is_async)`.
    #[getter]
    fn externs(&self) -> Vec<(String, bool)> {
        self.verified
            .module()
            .externs
            .iter()
            .map(|e| (e.name.clone(), e.is_async))
            .collect()
    }

    /// Behaviour names; an instanced one's instances are `Go#1`, … .
    #[getter]
    fn behaviours(&self) -> Vec<String> {
        self.verified
            .module()
            .behaviours
            .iter()
            .map(|b| b.name.clone())
            .collect()
    }

    fn __repr__(&self) -> String {
        format!("Program({:?})", self.name)
    }
}

fn compile_in(py: Python<'_>, sources: &Sources, load: Vec<Diag>, name: &str) -> PyResult<Program> {
    match rpl::compiler::compile_sources(sources, load) {
        Ok(c) => {
            let verified = rpl::verify(c.module).map_err(|e| {
                LoadError::new_err(format!(
                    "{name}: the verifier refused the compiled module: {e}"
                ))
            })?;
            Ok(Program {
                verified,
                warnings: diagnostics(sources, &c.warnings),
                name: name.to_owned(),
            })
        }
        Err(diags) => {
            let list = diagnostics(sources, &diags);
            let text: String = list.iter().map(|d| d.rendered.as_str()).collect();
            let errors = list.iter().filter(|d| d.severity == "error").count();
            let e = CompileError::new_err(format!("{name}: {errors} error(s)\n{text}"));
            e.value(py).setattr("diagnostics", list)?;
            Err(e)
        }
    }
}

/// Compiles and verifies `source` (named `name` in messages). A source
/// given as text has no imports (E0113); use `compile_file` for those.
///
/// Raises `CompileError`, whose `diagnostics` are `Diagnostic`s.
#[pyfunction]
#[pyo3(signature = (source, name = "main.rpl"))]
pub fn compile(py: Python<'_>, source: &str, name: &str) -> PyResult<Program> {
    compile_in(py, &Sources::single(name, source), Vec::new(), name)
}

/// Compiles and verifies the file at `path` with every file it imports.
/// Imports stay inside `import_root` (by default the file's folder), as
/// `rpl check --import-root` has it.
///
/// Raises `OSError` when the file cannot be read, `CompileError` otherwise.
#[pyfunction]
#[pyo3(signature = (path, *, import_root = None))]
pub fn compile_file(
    py: Python<'_>,
    path: std::path::PathBuf,
    import_root: Option<std::path::PathBuf>,
) -> PyResult<Program> {
    let name = path.display().to_string();
    let loaded = match &import_root {
        Some(root) => Sources::load_in(&path, root),
        None => Sources::load(&path),
    };
    let (sources, load) = loaded.map_err(|e| match e {
        ReadError::Io(e) => PyOSError::new_err(format!("{name}: {e}")),
        ReadError::NotUtf8(at) => PyValueError::new_err(format!("{name}: not UTF-8 at byte {at}")),
    })?;
    compile_in(py, &sources, load, &name)
}

/// The diagnostics of `source`, errors and warnings, without raising.
#[pyfunction]
#[pyo3(signature = (source, name = "main.rpl"))]
pub fn check(source: &str, name: &str) -> Vec<Diagnostic> {
    let sources = Sources::single(name, source);
    let checked = rpl::compiler::check_sources(&sources, Vec::new());
    diagnostics(&sources, &checked.diagnostics)
}

/// Loads and verifies bytecode (`.rplc` bytes, as `Program.to_bytes` or
/// `rpl build` make).
///
/// Raises `LoadError`.
#[pyfunction]
#[pyo3(signature = (bytecode, name = "program.rplc"))]
pub fn load(bytecode: &[u8], name: &str) -> PyResult<Program> {
    let verified =
        rpl::from_bytecode(bytecode).map_err(|e| LoadError::new_err(format!("{name}: {e}")))?;
    Ok(Program {
        verified,
        warnings: Vec::new(),
        name: name.to_owned(),
    })
}
