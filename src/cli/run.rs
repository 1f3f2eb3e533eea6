//! `rpl run`: a program on a scenario, with a readable trace, an optional
//! JSONL trace, progress and a summary.

use super::build::load_module;
use super::readable::{accounting, clock, readable, Style};
use super::{Color, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use rpl::trace::Body;
use rpl_bytecode::Module;
use rpl_harness::runner::Runner;
use rpl_harness::scenario::{parse_duration, RunLimits, Scenario};
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `rpl run`'s arguments, as clap reads them.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A `.rpl` source or a `.rplc` module.
    pub file: PathBuf,
    /// The scenario (default: FILE.toml beside the program, if there
    /// is one; otherwise 10 ms ticks from 00:00 for one hour).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Run this many ticks (overrides the scenario).
    #[arg(long, conflicts_with = "for_")]
    pub ticks: Option<u64>,
    /// Run this long in virtual time, e.g. `2h` or `90s` (overrides the
    /// scenario).
    #[arg(long = "for", id = "for_")]
    pub for_: Option<String>,
    /// Write the trace as JSON Lines here.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Print no readable trace, only the summary.
    #[arg(long)]
    pub quiet: bool,
    /// Add a `tick_stats` record per tick to the JSONL trace.
    #[arg(long)]
    pub tick_stats: bool,
    /// Record every tick's inputs and the trace here, for `rpl replay`.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// When to use colour.
    #[arg(long, value_enum, default_value = "auto")]
    pub color: Color,
    /// Limits from the flags; they override the scenario's `[limits]`.
    #[command(flatten)]
    pub limits: LimitFlags,
    /// The seed of `random()` (overrides the scenario's `[run] seed`;
    /// default 0). Records keep it.
    #[arg(long)]
    pub seed: Option<u64>,
    /// The tick period, e.g. `10ms` or `1ms` (overrides the scenario).
    #[arg(long)]
    pub period: Option<String>,
    /// The clock at tick 0, HH:MM or HH:MM:SS (overrides the scenario;
    /// a live run without it starts at the UTC time of day).
    #[arg(long)]
    pub start: Option<String>,
    /// Run live on the robot, bound by this binding file (ROS 2 or
    /// zenoh; docs/ros2.md). Needs a build with `--features live`.
    #[arg(long, conflicts_with_all = ["scenario_bag", "scenario"])]
    pub live: Option<PathBuf>,
    /// Drive the run from a recorded MCAP bag (with `--bind`).
    #[arg(long = "bag", id = "scenario_bag", requires = "bind")]
    pub bag: Option<PathBuf>,
    /// The binding file that maps the bag's topics (with `--bag`).
    #[arg(long, requires = "scenario_bag")]
    pub bind: Option<PathBuf>,
    /// Also write the trace as MCAP (JSON messages with schemas), to
    /// open beside the robot's own logs.
    #[arg(long)]
    pub trace_mcap: Option<PathBuf>,
}

/// The limit flags of `rpl run`, each within the VM's own range.
#[derive(clap::Args, Debug, Default)]
pub struct LimitFlags {
    /// Most behaviours (green threads) the program may have (overrides
    /// the scenario's `[limits]`; default 4096).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_LIMITS.threads as u64))]
    pub threads: Option<u64>,
    /// Behaviour instructions per tick, all together (default 100000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_FUEL))]
    pub budget: Option<u64>,
    /// Behaviour instructions per tick, each (default 10000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_FUEL))]
    pub slice: Option<u64>,
    /// Bytes of live strings (default 1048576).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_LIMITS.string_bytes as u64))]
    pub string_bytes: Option<u64>,
    /// Events `emit` may queue in one tick (default 4096).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_LIMITS.queued_events as u64))]
    pub queued_events: Option<u64>,
    /// Detector, handler and hook instructions per tick, all together
    /// (default 1000000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_FUEL))]
    pub bounded_budget: Option<u64>,
    /// Bytes `log(...)` may write in one tick (default 65536).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_LIMITS.log_bytes as u64))]
    pub log_bytes: Option<u64>,
    /// Bytes of strings and registers together (default 67108864).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=rpl_vm::MAX_LIMITS.memory_bytes as u64))]
    pub memory_bytes: Option<u64>,
}

impl LimitFlags {
    /// The flags as scenario limits (the ranges fit `usize`: clap checked
    /// them against the VM's maxima).
    pub fn limits(&self) -> RunLimits {
        let size = |n: Option<u64>| n.map(|n| n as usize);
        RunLimits {
            threads: size(self.threads),
            budget: self.budget,
            slice: self.slice,
            string_bytes: size(self.string_bytes),
            queued_events: size(self.queued_events),
            bounded_budget: self.bounded_budget,
            log_bytes: size(self.log_bytes),
            memory_bytes: size(self.memory_bytes),
        }
    }
}

/// Why a run ends before its summary: the exit code, and what to say
/// (`None`: the function that refused has said it).
pub struct Stop {
    code: i32,
    say: Option<String>,
}

impl Stop {
    fn usage(say: impl Into<String>) -> Stop {
        Stop {
            code: EXIT_USAGE,
            say: Some(say.into()),
        }
    }

    fn errors(say: impl Into<String>) -> Stop {
        Stop {
            code: EXIT_ERRORS,
            say: Some(say.into()),
        }
    }
}

/// A refusal already said, by the loaders that print their own.
impl From<i32> for Stop {
    fn from(code: i32) -> Stop {
        Stop { code, say: None }
    }
}

/// Why `--live`, `--bag` and `--bind` are not in this build.
#[cfg(not(feature = "live"))]
fn no_bridge(flag: &str) -> i32 {
    eprintln!("error: {flag} needs the ROS 2 / zenoh bridge, which this `rpl` was built without; build it with `cargo build --release --features live` (docs/ros2.md)");
    EXIT_USAGE
}

/// `--period` and `--start`, checked.
fn clock_flags(args: &Args) -> Result<(Option<i64>, Option<i64>), i32> {
    let period = match &args.period {
        None => None,
        Some(p) => match parse_duration(p) {
            Some(us) if us >= 1 => Some(us),
            _ => {
                eprintln!(
                    "error: --period `{p}` is not a positive duration (e.g. 10ms, 1ms, 500us)"
                );
                return Err(EXIT_USAGE);
            }
        },
    };
    let start = match &args.start {
        None => None,
        Some(s) => match rpl_harness::scenario::parse_time_of_day(s) {
            Some(us) => Some(us),
            None => {
                eprintln!("error: --start `{s}` is not a time of day (HH:MM or HH:MM:SS)");
                return Err(EXIT_USAGE);
            }
        },
    };
    Ok((period, start))
}

/// Loads the program: a module file, or a source to compile.
pub fn load_program(file: &Path, color: Color) -> Result<rpl_vm::Verified, i32> {
    load_program_with(file, color, true)
}

/// [`load_program`]; `warnings`: whether a source's warnings are printed.
pub fn load_program_with(
    file: &Path,
    color: Color,
    warnings: bool,
) -> Result<rpl_vm::Verified, i32> {
    if file.extension().is_some_and(|x| x == "rplc") {
        return load_module(file);
    }
    let module = super::build::compile_file_with(file, color, warnings)?;
    rpl_vm::verify(module).map_err(|e| {
        eprintln!("error: the compiled program fails verification (a compiler bug, please report it): {e}");
        EXIT_ERRORS
    })
}

/// The scenario: the one named, else FILE.toml beside the program, else
/// the defaults.
pub fn load_scenario(
    file: &Path,
    named: Option<&Path>,
    module: &Module,
) -> Result<(Scenario, Option<PathBuf>), i32> {
    let path = match named {
        Some(p) => Some(p.to_path_buf()),
        None => Some(file.with_extension("toml")).filter(|p| p.is_file()),
    };
    let Some(path) = path else {
        return Ok((Scenario::defaults(), None));
    };
    let text = match super::read_input(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read scenario `{}`: {e}", path.display());
            return Err(EXIT_USAGE);
        }
    };
    match Scenario::parse(&text, &path.display().to_string(), module) {
        Ok(s) => Ok((s, Some(path))),
        Err(e) => {
            eprintln!("error: {e}");
            Err(EXIT_ERRORS)
        }
    }
}

/// The trace file's first line: `{"kind":"header", …}` (spec/semantics.md
/// §2.10).
fn trace_header(program: &Path, scenario: Option<&Path>, runner: &Runner) -> String {
    let c = runner.vm.config();
    let l = &c.limits;
    serde_json::json!({
        "kind": "header",
        "program": program.display().to_string(),
        "scenario": scenario.map(|p| p.display().to_string()),
        "start": clock(c.start_us, 0),
        "start_us": c.start_us,
        "period_us": c.period_us,
        "ticks": runner.ticks(),
        "seed": c.seed,
        "limits": {
            "threads": l.threads,
            "budget": c.budget,
            "slice": c.slice,
            "bounded_budget": c.bounded_budget,
            "string_bytes": l.string_bytes,
            "memory_bytes": l.memory_bytes,
            "queued_events": l.queued_events,
            "log_bytes": l.log_bytes,
            "call_depth": l.call_depth,
        },
    })
    .to_string()
}

/// Sensor values for the trace file (`{"kind":"sensor", …}` lines, for
/// `rpl timeline --plot`): a sensor's line is written when its value
/// changes, a float sensor's at most once in [`SENSOR_EVERY_US`] of virtual
/// time (its latest value then), so that a ramp costs a line per period,
/// not per tick.
struct SensorLines {
    /// Per sensor: the value last seen, whether it is not written yet,
    /// and when it was last written.
    state: Vec<(Option<rpl::Value>, bool, i64)>,
    /// `t_ms` with three decimals, as the run's records write it.
    decimals: bool,
}

/// How often a changing float sensor is written to the trace file.
const SENSOR_EVERY_US: i64 = 10_000_000;

impl SensorLines {
    fn new(m: &Module, period_us: i64) -> SensorLines {
        SensorLines {
            state: vec![(None, false, i64::MIN / 2); m.sensors.len()],
            decimals: period_us % 1000 != 0,
        }
    }

    fn write(
        &mut self,
        out: &mut impl Write,
        m: &Module,
        tick: u64,
        now_us: i64,
        given: &[(rpl::SensorId, rpl::Value)],
    ) -> std::io::Result<()> {
        for (s, v) in given {
            if let Some(st) = self.state.get_mut(s.ix()) {
                if st.0.as_ref() != Some(v) {
                    st.0 = Some(v.clone());
                    st.1 = true;
                }
            }
        }
        for s in 0..self.state.len() {
            let float = m.sensors[s].ty == rpl::Type::Float;
            let (_, dirty, last) = self.state[s];
            if dirty && (!float || now_us - last >= SENSOR_EVERY_US) {
                self.line(out, m, s, tick, now_us)?;
            }
        }
        Ok(())
    }

    /// Writes what is not written yet, at the run's last tick.
    fn flush(
        &mut self,
        out: &mut impl Write,
        m: &Module,
        tick: u64,
        now_us: i64,
    ) -> std::io::Result<()> {
        for s in 0..self.state.len() {
            if self.state[s].1 {
                self.line(out, m, s, tick, now_us)?;
            }
        }
        Ok(())
    }

    fn line(
        &mut self,
        out: &mut impl Write,
        m: &Module,
        s: usize,
        tick: u64,
        now_us: i64,
    ) -> std::io::Result<()> {
        let st = &mut self.state[s];
        st.1 = false;
        st.2 = now_us;
        let Some(v) = &st.0 else { return Ok(()) };
        let mut value = String::new();
        rpl::trace::write_value(&mut value, v, m.sensors[s].ty, &m.types);
        let mut t_ms = String::new();
        rpl::trace::write_ms(&mut t_ms, now_us, self.decimals);
        writeln!(
            out,
            "{{\"tick\":{tick},\"t_ms\":{t_ms},\"kind\":\"sensor\",\"sensor\":{},\"value\":{value}}}",
            serde_json::Value::String(m.sensors[s].name.clone())
        )
    }
}

pub fn run(args: Args) -> i32 {
    match run_to_end(&args) {
        Ok(()) => EXIT_OK,
        Err(Stop { code, say }) => {
            if let Some(say) = say {
                eprintln!("error: {say}");
            }
            code
        }
    }
}

/// What a run counts for its summary.
#[derive(Default)]
struct Tally {
    events: u64,
    faults: u64,
    instructions: u64,
    /// The tick that ran the most instructions, and how many: a
    /// deterministic measure (wall time per tick would cost more to take
    /// than an idle tick does to run).
    worst: (u64, u64),
}

/// Everything a run writes besides stderr, and what it counts: the JSONL
/// trace with its sensor lines, the record, the MCAP trace and the
/// readable trace on stdout. Each tick goes to all of them through
/// [`Outputs::tick`], in one order.
struct Outputs<'a> {
    module: &'a Module,
    period_us: i64,
    start_us: i64,
    jsonl: Option<BufWriter<std::fs::File>>,
    sensors: SensorLines,
    record: Option<rpl_harness::record::Recorder<BufWriter<std::fs::File>>>,
    mcap: Option<super::mcap_trace::McapTrace>,
    /// The readable trace, unless `--quiet`.
    readable: Option<Style>,
    stdout: BufWriter<std::io::StdoutLock<'static>>,
    /// A failed write to stdout: the run goes on (its trace and record
    /// stay whole) and the failure is reported when it ends.
    stdout_failed: Option<(u64, std::io::Error)>,
    tally: Tally,
}

const TRACE_FAILED: &str = "cannot write the trace";

impl<'a> Outputs<'a> {
    /// Opens every output the flags name (checked against the run's
    /// inputs first, so that none is overwritten).
    fn open(
        args: &Args,
        runner: &Runner,
        module: &'a Module,
        scenario_path: Option<&Path>,
        base_ns: u64,
    ) -> Result<Outputs<'a>, Stop> {
        let mut inputs: Vec<&Path> = vec![args.file.as_path()];
        inputs.extend(scenario_path);
        inputs.extend(args.bag.iter().chain(&args.bind).map(PathBuf::as_path));
        for out in args
            .trace
            .iter()
            .chain(&args.record)
            .chain(&args.trace_mcap)
        {
            if super::is_an_input(out, &inputs) {
                return Err(Stop::usage(format!(
                    "`{}` is an input of this run; choose another output",
                    out.display()
                )));
            }
        }
        if let (Some(t), Some(r)) = (&args.trace, &args.record) {
            if t == r || super::is_an_input(t, &[r.as_path()]) {
                return Err(Stop::usage("--trace and --record name the same file"));
            }
        }
        let config = runner.vm.config();
        let mut jsonl = args
            .trace
            .as_deref()
            .map(super::create_output)
            .transpose()?
            .map(BufWriter::new);
        // The trace file opens with a header (what ran, and how), so that
        // tools need not be told the start or the period.
        if let Some(t) = jsonl.as_mut() {
            let line = trace_header(&args.file, scenario_path, runner);
            writeln!(t, "{line}").map_err(|_| Stop::usage(TRACE_FAILED))?;
        }
        let record = match &args.record {
            Some(p) => {
                let f = super::create_output(p)?;
                let name = args.file.display().to_string();
                let r = rpl_harness::record::Recorder::start(BufWriter::new(f), &name, runner)
                    .map_err(|e| Stop::usage(format!("cannot write `{}`: {e}", p.display())))?;
                Some(r)
            }
            None => None,
        };
        let mcap = match &args.trace_mcap {
            Some(p) => Some(super::mcap_trace::open(p, base_ns, config.period_us)?),
            None => None,
        };
        Ok(Outputs {
            module,
            period_us: config.period_us,
            start_us: config.start_us,
            jsonl,
            sensors: SensorLines::new(module, config.period_us),
            record,
            mcap,
            readable: (!args.quiet).then(|| Style::for_output(args.color)),
            stdout: BufWriter::new(std::io::stdout().lock()),
            stdout_failed: None,
            tally: Tally::default(),
        })
    }

    /// Ticks `from` to `at` were idle and jumped over.
    fn idle(&mut self, from: u64, at: u64) -> Result<(), Stop> {
        if let Some(w) = self.record.as_mut() {
            w.idle(from, at)
                .map_err(|e| Stop::usage(format!("cannot write the record: {e}")))?;
        }
        Ok(())
    }

    /// The tick `runner` just ran, to every output.
    fn tick(&mut self, runner: &Runner) -> Result<(), Stop> {
        let report = runner.vm.last_report();
        let tick = report.tick;
        let spent = report.stats.instructions + report.stats.bounded_instructions;
        self.tally.instructions += spent;
        if spent > self.tally.worst.1 {
            self.tally.worst = (tick, spent);
        }
        if let Some(w) = self.record.as_mut() {
            w.tick(runner)
                .map_err(|e| Stop::usage(format!("cannot write the record: {e}")))?;
        }
        let m = self.module;
        if let Some(t) = self.jsonl.as_mut() {
            let now_us = tick as i64 * self.period_us;
            self.sensors
                .write(t, m, tick, now_us, &runner.last_inputs.sensors)
                .map_err(|_| Stop::usage(TRACE_FAILED))?;
        }
        for r in report.records {
            match r.body {
                Body::Event { .. } => self.tally.events += 1,
                Body::Fault { .. } => self.tally.faults += 1,
                _ => {}
            }
            if let Some(t) = self.jsonl.as_mut() {
                writeln!(t, "{}", r.to_json(m)).map_err(|_| Stop::usage(TRACE_FAILED))?;
            }
            if let Some(w) = self.mcap.as_mut() {
                w.record(tick, &r.to_json(m))
                    .map_err(|e| Stop::usage(format!("cannot write the MCAP trace: {e}")))?;
            }
            if let (Some(style), None) = (&self.readable, &self.stdout_failed) {
                if let Some(line) = readable(r, m, style, self.start_us) {
                    if let Err(e) = writeln!(self.stdout, "{line}") {
                        self.stdout_failed = Some((tick, e));
                    }
                }
            }
        }
        Ok(())
    }

    /// Flushes stdout now (for the progress line), keeping a failure.
    fn flush_stdout(&mut self, tick: u64) {
        if self.stdout_failed.is_none() {
            if let Err(e) = self.stdout.flush() {
                self.stdout_failed = Some((tick, e));
            }
        }
    }

    /// Ends every output after `total` ticks; what was counted, and a
    /// failed write to stdout if there was one.
    fn finish(mut self, total: u64) -> Result<(Tally, Option<(u64, std::io::Error)>), Stop> {
        if let Some(t) = self.jsonl.as_mut() {
            let last = total.saturating_sub(1);
            self.sensors
                .flush(t, self.module, last, last as i64 * self.period_us)
                .map_err(|_| Stop::usage(TRACE_FAILED))?;
        }
        self.flush_stdout(total);
        if let Some(w) = self.record {
            w.finish(total)
                .map_err(|e| Stop::usage(format!("cannot write the record: {e}")))?;
        }
        if let Some(mut t) = self.jsonl {
            t.flush().map_err(|_| Stop::usage(TRACE_FAILED))?;
        }
        if let Some(w) = self.mcap {
            w.finish()
                .map_err(|e| Stop::usage(format!("cannot write the MCAP trace: {e}")))?;
        }
        Ok((self.tally, self.stdout_failed))
    }
}

/// The scenario as the flags change it, and tick 0's log time for a
/// `--trace-mcap` (the bag's day, or the scenario's `[run] date`).
fn scenario_for(
    args: &Args,
    module: &Module,
    period: Option<i64>,
    start: Option<i64>,
) -> Result<(Scenario, Option<PathBuf>, u64), Stop> {
    let (mut scenario, path) = load_scenario(&args.file, args.scenario.as_deref(), module)?;
    if let Some(p) = period {
        scenario.period_us = p;
    }
    if let Some(s) = start {
        scenario.start_us = s;
    }
    scenario.limits = scenario.limits.overridden_by(&args.limits.limits());
    if let Some(s) = args.seed {
        scenario.seed = s;
    }
    #[cfg_attr(not(feature = "live"), allow(unused_mut))]
    let mut base_ns =
        (scenario.date_days * 86_400_000_000 + scenario.start_us).max(0) as u64 * 1000;
    #[cfg(feature = "live")]
    if let Some(bag) = &args.bag {
        let Some(bind) = &args.bind else {
            return Err(Stop::usage("--bag needs --bind BINDING to map its topics"));
        };
        base_ns = super::live::bag_scenario(bag, bind, module, &mut scenario, start.is_some())?;
    }
    Ok((scenario, path, base_ns))
}

/// The runner, with the run's length from `--ticks` or `--for`.
fn runner_for(args: &Args, program: rpl_vm::Verified, scenario: Scenario) -> Result<Runner, Stop> {
    let period_us = scenario.period_us;
    let config = rpl_vm::Config {
        tick_stats: args.tick_stats,
        ..rpl_vm::Config::default()
    };
    let mut runner =
        Runner::new(program, scenario, config).map_err(|e| Stop::errors(e.to_string()))?;
    if let Some(n) = args.ticks {
        // As `[run] ticks`: a run virtual time (µs in an i64) cannot hold
        // is refused, not run on and on.
        if (n as i128) * (period_us as i128) > i64::MAX as i128 {
            return Err(Stop::usage(format!(
                "--ticks {n} × the period does not fit in virtual time (about 292,000 years)"
            )));
        }
        runner.set_ticks(n);
    }
    for w in runner.vm.warnings() {
        eprintln!("warning: {w}");
    }
    if let Some(d) = &args.for_ {
        let us = parse_duration(d).ok_or_else(|| {
            Stop::usage(format!(
                "--for `{d}` is not a duration (write number-unit pairs: 90s, 2h, 1h30min)"
            ))
        })?;
        runner.set_ticks((us.max(0) as u64).div_ceil(period_us as u64));
    }
    Ok(runner)
}

fn run_to_end(args: &Args) -> Result<(), Stop> {
    let (period, start) = clock_flags(args)?;
    #[cfg(not(feature = "live"))]
    for (set, flag) in [
        (args.live.is_some(), "--live"),
        (args.bag.is_some(), "--bag"),
        (args.bind.is_some(), "--bind"),
    ] {
        if set {
            return Err(no_bridge(flag).into());
        }
    }
    let program = load_program(&args.file, args.color)?;
    let module = program.module().clone();
    #[cfg(feature = "live")]
    if let Some(binding) = &args.live {
        return match live(program, binding.clone(), period, start, args) {
            EXIT_OK => Ok(()),
            code => Err(code.into()),
        };
    }
    let (scenario, scenario_path, base_ns) = scenario_for(args, &module, period, start)?;
    let start_us = scenario.start_us;
    let period_us = scenario.period_us;
    let mut runner = runner_for(args, program, scenario)?;
    // Timed changes the run never reaches are dropped: say so, each with
    // its line, before anything runs.
    if let Some(file) = &scenario_path {
        let show = |us: i64| {
            let mut s = String::new();
            let _ = rpl_bytecode::duration::write(us, &mut s);
            s
        };
        for (i, line, t) in runner.scenario().after_the_end(runner.ticks()) {
            eprintln!(
                "warning: {}:{line}: `at[{i}]` at {} comes after the end of the run ({} ticks of {}): it never happens",
                file.display(),
                show(t),
                runner.ticks(),
                show(period_us),
            );
        }
    }
    let mut out = Outputs::open(args, &runner, &module, scenario_path.as_deref(), base_ns)?;
    let total = runner.ticks();
    match &scenario_path {
        Some(p) => eprintln!(
            "running `{}` on `{}`: {total} ticks of {} ms",
            args.file.display(),
            p.display(),
            period_us as f64 / 1000.0
        ),
        None => eprintln!(
            "running `{}` with no scenario: {total} ticks of {} ms",
            args.file.display(),
            period_us as f64 / 1000.0
        ),
    }
    let wall = Instant::now();
    let mut last_progress = Instant::now();
    let mut steps = 0u64;
    loop {
        // Idle ticks (nothing due in the VM, no input from the scenario)
        // are jumped over: the same run and trace, in constant time.
        let from = runner.vm.tick_number();
        let at = runner.advance_to(total);
        out.idle(from, at)?;
        if at >= total {
            break;
        }
        steps += 1;
        let tick = runner.step().tick;
        out.tick(&runner)?;
        // The clock is read once in 1024 ticks run, not on every tick.
        if steps % 1024 == 0 && last_progress.elapsed().as_secs() >= 2 {
            last_progress = Instant::now();
            out.flush_stdout(tick);
            eprintln!(
                "… {}% ({} of {total} ticks)",
                tick * 100 / total.max(1),
                tick + 1
            );
        }
    }
    let (tally, stdout_failed) = out.finish(total)?;
    for e in &runner.errors {
        eprintln!("warning: {e}");
    }
    summary(
        &runner,
        &module,
        &tally,
        total,
        start_us,
        period_us,
        wall.elapsed().as_secs_f64(),
    );
    if let Some((tick, e)) = stdout_failed {
        return Err(Stop::usage(format!(
            "the readable trace could not be written to stdout from tick {tick} on: {e}"
        )));
    }
    Ok(())
}

/// The run's last lines on stderr: what it did, and its accounting.
fn summary(
    runner: &Runner,
    module: &Module,
    tally: &Tally,
    total: u64,
    start_us: i64,
    period_us: i64,
    secs: f64,
) {
    let virtual_s = total as f64 * period_us as f64 / 1e6;
    let mut states: BTreeMap<&str, usize> = BTreeMap::new();
    for b in 0..module.behaviour_slots() as u32 {
        *states
            .entry(runner.vm.state(rpl::BehId(b)).name())
            .or_insert(0) += 1;
    }
    let states: Vec<String> = states.iter().map(|(s, n)| format!("{n} {s}")).collect();
    let states = if states.is_empty() {
        vec!["none".to_owned()]
    } else {
        states
    };
    let (worst_tick, worst) = tally.worst;
    eprintln!(
        "summary: {total} ticks ({} of virtual time in {:.2} s), {}, {}, {}; behaviours: {}; worst tick: {} at {} ({} instructions); {:.0}x real time",
        rpl::Value::Int((virtual_s * 1e6) as i64).display(rpl::Type::Duration),
        secs,
        super::count(tally.events, "event"),
        super::count(tally.faults, "fault"),
        super::count(tally.instructions, "instruction"),
        states.join(", "),
        worst_tick,
        clock(start_us, worst_tick as i64 * period_us),
        worst,
        if secs > 0.0 { virtual_s / secs } else { 0.0 }
    );
    for line in accounting(module, runner.vm.counters()) {
        eprintln!("  {line}");
    }
}

/// `--live`: the run on the robot (`live.rs`).
#[cfg(feature = "live")]
fn live(
    program: rpl_vm::Verified,
    binding: PathBuf,
    period: Option<i64>,
    start: Option<i64>,
    args: &Args,
) -> i32 {
    let mut config = rpl_vm::Config {
        tick_stats: args.tick_stats,
        seed: args.seed.unwrap_or(0),
        period_us: period.unwrap_or(10_000),
        // The robot's clock: UTC time of day, unless --start says.
        start_us: start.unwrap_or_else(|| {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as i64);
            now.rem_euclid(86_400_000_000)
        }),
        ..rpl_vm::Config::default()
    };
    args.limits.limits().apply(&mut config);
    let ticks = match (&args.for_, args.ticks) {
        (_, Some(n)) => Some(n),
        (Some(d), None) => match parse_duration(d) {
            Some(us) => Some((us.max(0) as u64).div_ceil(config.period_us as u64)),
            None => {
                eprintln!("error: --for `{d}` is not a duration (write number-unit pairs: 90s, 2h, 1h30min)");
                return EXIT_USAGE;
            }
        },
        (None, None) => None,
    };
    let style = Style::for_output(args.color);
    super::live::run(
        program,
        super::live::LiveArgs {
            file: args.file.clone(),
            binding,
            config,
            start_given: start.is_some(),
            ticks,
            trace: args.trace.clone(),
            trace_mcap: args.trace_mcap.clone(),
            record: args.record.clone(),
            quiet: args.quiet,
            style,
        },
    )
}

pub fn replay(path: &Path, program: Option<&Path>) -> i32 {
    let text = match super::read_input(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", path.display());
            return EXIT_USAGE;
        }
    };
    let rec = match rpl_harness::record::Record::parse(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: `{}` {e}", path.display());
            return EXIT_ERRORS;
        }
    };
    let file = program
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(&rec.program));
    let verified = match load_program(&file, Color::Auto) {
        Ok(p) => p,
        Err(code) => return code,
    };
    match rec.replay(verified) {
        Ok((ticks, records)) => {
            eprintln!("replay identical: {ticks} ticks, {records} trace records");
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_ERRORS
        }
    }
}
