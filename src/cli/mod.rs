//! Command-line parsing and dispatch. Every command returns its exit code;
//! nothing here panics on user input.
//!
//! Exit codes: 0 success, 1 the input has errors, 2 usage error (bad flags,
//! a file that cannot be read).

/// `eprintln!` that cannot panic: when stderr is full or a closed pipe,
/// the message is lost, not the run. (Textual scope: every command module
/// below uses this one.)
macro_rules! eprintln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod build;
mod check;
mod debug;
mod fmt;
mod framing;
#[cfg(feature = "live")]
mod live;
mod lsp;
mod lsp_transport;
mod mcap_trace;
mod readable;
mod run;
mod test;

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Exit code: the command succeeded.
pub const EXIT_OK: i32 = 0;
/// Exit code: the input has errors.
pub const EXIT_ERRORS: i32 = 1;
/// Exit code: the command line was wrong, or a file could not be read.
pub const EXIT_USAGE: i32 = 2;

/// The largest scenario, record or trace file the CLI reads: parsing costs
/// a multiple of the file in memory, so a bigger one is refused up front.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads a text input (scenario, record, trace) of at most
/// [`MAX_INPUT_BYTES`].
pub fn read_input(path: &std::path::Path) -> Result<String, String> {
    let bytes =
        rpl_compiler::sources::read_bounded(path, MAX_INPUT_BYTES).map_err(|e| e.to_string())?;
    String::from_utf8(bytes)
        .map_err(|e| format!("it is not UTF-8 (at byte {})", e.utf8_error().valid_up_to()))
}

/// Creates an output file (a trace, a record), or says why not and gives
/// the exit code.
pub fn create_output(path: &std::path::Path) -> Result<std::fs::File, i32> {
    std::fs::File::create(path).map_err(|e| {
        eprintln!("error: cannot write `{}`: {e}", path.display());
        EXIT_USAGE
    })
}

/// The paths a command was given, or `.` when it was given none.
pub fn paths_or_here(paths: &[PathBuf]) -> Vec<PathBuf> {
    if paths.is_empty() {
        vec![PathBuf::from(".")]
    } else {
        paths.to_vec()
    }
}

/// "1 fault", "3 faults".
pub fn count(n: impl Into<u64>, what: &str) -> String {
    let n = n.into();
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// Whether writing `output` would overwrite one of `inputs`.
pub fn is_an_input(output: &std::path::Path, inputs: &[&std::path::Path]) -> bool {
    let Ok(out) = std::fs::canonicalize(output) else {
        return false;
    };
    inputs
        .iter()
        .any(|i| std::fs::canonicalize(i).is_ok_and(|p| p == out))
}

#[derive(Parser)]
#[command(
    name = "rpl",
    version,
    about = "RPL: a robot programming language based on reactive agents"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The folder that imports may reach into (default: each main file's
    /// own folder and those under it; spec/grammar.md, "Imports").
    #[arg(long, global = true, value_name = "DIR")]
    import_root: Option<PathBuf>,
}

/// `--import-root`, for every program this process loads.
static IMPORT_ROOT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// The files of the program whose main file `file` holds `text`, its
/// imports kept inside the import root.
pub fn load_sources(
    file: &std::path::Path,
    text: String,
) -> (
    rpl_compiler::sources::Sources,
    Vec<rpl_compiler::Diagnostic>,
) {
    match IMPORT_ROOT.get() {
        Some(root) => rpl_compiler::sources::Sources::load_main_in(file, text, root),
        None => rpl_compiler::sources::Sources::load_main(file, text),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Color {
    Auto,
    Always,
    Never,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// rustc-style: header, file:line:col, source excerpt, help.
    Human,
    /// One line per diagnostic: `file:line:col: error[E0200]: message`.
    Short,
}

// Parsed once per process: the size of the `run` variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// A language server over stdio, for editors (docs/editors.md).
    Lsp,
    /// Format `.rpl` files in place (docs/editors.md).
    Fmt {
        /// Files or folders (default: `.`).
        paths: Vec<PathBuf>,
        /// Change nothing; list the files that would change, and fail if
        /// there are any.
        #[arg(long)]
        check: bool,
    },
    /// Run programs against their `.expect` files (spec/expect.md).
    Test {
        /// Folders to search for `.expect` files, `.expect` files, or
        /// programs (`NAME.rpl`: its `NAME.expect`). Default: `.`.
        paths: Vec<PathBuf>,
        /// Write the expectation (every record of the run) of each
        /// program that has none or fails.
        #[arg(long)]
        bless: bool,
        /// When to use colour in diagnostics.
        #[arg(long, value_enum, default_value = "auto")]
        color: Color,
    },
    /// Check source files and print their diagnostics.
    Check {
        /// The `.rpl` files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// How to print diagnostics.
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        /// When to use colour.
        #[arg(long, value_enum, default_value = "auto")]
        color: Color,
        /// Treat warnings as errors.
        #[arg(long)]
        deny_warnings: bool,
        /// Print each rule's priority level (highest first) on stdout.
        #[arg(long)]
        levels: bool,
    },
    /// Compile a program to bytecode.
    Build {
        /// The `.rpl` source.
        file: PathBuf,
        /// Where to write the module (default: the source with `.rplc`).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Leave out the debug information (line tables and locals): a
        /// smaller module, whose faults name no line and which `rpl debug`
        /// cannot step by line.
        #[arg(long)]
        strip: bool,
        /// When to use colour in diagnostics.
        #[arg(long, value_enum, default_value = "auto")]
        color: Color,
    },
    /// Run a program on a scenario and print what its behaviours do.
    Run(run::Args),
    /// Debug a run over the Debug Adapter Protocol on stdio: step it
    /// forwards and backwards (docs/debugging.md).
    Debug {
        /// A program (`.rpl`, `.rplc`) to run on its scenario first, or a
        /// record (any other file: `rpl run --record`'s); or name them in
        /// the client's `launch` request.
        file: Option<PathBuf>,
        /// The scenario for a program (default: FILE.toml beside it).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Start at the start of this tick (a timeline names its ticks).
        #[arg(long)]
        at: Option<u64>,
    },
    /// Re-run a record made with `rpl run --record` and check that the
    /// trace is identical.
    Replay {
        /// The record file.
        record: PathBuf,
        /// The program (default: the one the record names).
        #[arg(long)]
        program: Option<PathBuf>,
    },
    /// Draw a JSONL trace as a timeline: one lane per behaviour.
    Timeline {
        /// The trace, from `rpl run --trace`.
        trace: PathBuf,
        /// Where to write the SVG.
        #[arg(short, long, default_value = "timeline.svg")]
        output: PathBuf,
        /// The clock at tick 0 (HH:MM or HH:MM:SS), for the axis labels
        /// (default: the trace's header).
        #[arg(long)]
        start: Option<String>,
        /// Sensors to plot above the lanes, comma-separated:
        /// `--plot battery,front_dist`.
        #[arg(long, value_delimiter = ',')]
        plot: Vec<String>,
        /// One time scale for the whole run, without folding quiet
        /// stretches.
        #[arg(long)]
        proportional: bool,
    },
    /// Print a module's tables and code, with source names and lines.
    Disasm {
        /// A `.rplc` module, or a `.rpl` source to compile first.
        file: PathBuf,
    },
}

pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { EXIT_OK };
            let _ = e.print();
            return code;
        }
    };
    if let Some(root) = cli.import_root {
        if !root.is_dir() {
            eprintln!("error: --import-root `{}` is not a folder", root.display());
            return EXIT_USAGE;
        }
        let _ = IMPORT_ROOT.set(root);
    }
    match cli.command {
        Command::Check {
            files,
            format,
            color,
            deny_warnings,
            levels,
        } => check::run(&files, format, color, deny_warnings, levels),
        Command::Build {
            file,
            output,
            strip,
            color,
        } => build::build(&file, output, strip, color),
        Command::Disasm { file } => build::disasm(&file),
        Command::Lsp => lsp::run(),
        Command::Fmt { paths, check } => fmt::run(&paths, check),
        Command::Test {
            paths,
            bless,
            color,
        } => test::run(&paths, bless, color),
        Command::Timeline {
            trace,
            output,
            start,
            plot,
            proportional,
        } => timeline(&trace, &output, start.as_deref(), plot, proportional),
        Command::Run(args) => run::run(args),
        Command::Replay { record, program } => run::replay(&record, program.as_deref()),
        Command::Debug { file, scenario, at } => debug::run(debug::Args { file, scenario, at }),
    }
}

fn timeline(
    trace: &std::path::Path,
    output: &std::path::Path,
    start: Option<&str>,
    plot: Vec<String>,
    proportional: bool,
) -> i32 {
    let start_ms = match start {
        Some(s) => match rpl_harness::scenario::parse_time_of_day(s) {
            Some(us) => Some(us as f64 / 1000.0),
            None => {
                eprintln!("error: --start `{s}` is not a time of day (HH:MM or HH:MM:SS)");
                return EXIT_USAGE;
            }
        },
        None => None,
    };
    if is_an_input(output, &[trace]) {
        eprintln!(
            "error: `{}` is the input; choose another output",
            output.display()
        );
        return EXIT_USAGE;
    }
    let text = match read_input(trace) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", trace.display());
            return EXIT_USAGE;
        }
    };
    let opts = rpl_harness::timeline::Options {
        start_ms,
        plot,
        layout: if proportional {
            rpl_harness::timeline::Layout::Proportional
        } else {
            rpl_harness::timeline::Layout::Folded
        },
    };
    let svg = match rpl_harness::timeline::render(&text, &opts) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: `{}` {e}", trace.display());
            return EXIT_ERRORS;
        }
    };
    if let Err(e) = std::fs::write(output, svg) {
        eprintln!("error: cannot write `{}`: {e}", output.display());
        return EXIT_USAGE;
    }
    eprintln!("wrote `{}`", output.display());
    EXIT_OK
}
