//! `rpl run --live BINDING`: the program on the real-time `Runtime`
//! thread, its sensors, events and externs bound to the robot over zenoh.
//!
//! The tick thread never waits for the network: subscriber callbacks feed
//! the Runtime's input queue, sync externs hand their messages to the
//! bridge's publisher thread, and this thread (the output reader) starts
//! async calls and notices from each tick's output and writes the traces.
//! `--record` is written from the tick thread's observer, so it holds every
//! tick's inputs exactly as the VM saw them even when the output queue
//! merged ticks; `rpl replay` re-runs it offline.

use super::readable::{accounting, readable, Style};
use super::{EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crossbeam_channel::{bounded, TrySendError};
use rpl::runtime::{Input, Runtime, SimClock, TickOutput};
use rpl::trace::Body;
use rpl_bridge::binding::Binding;
use rpl_bridge::live::{Bridge, BridgeStats, Problem};
use rpl_bytecode::Module;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Record chunks (one per tick) waiting for the writer thread, at most.
const RECORD_QUEUE: usize = 1 << 16;
/// How long after the start a session that reaches no router or peer is
/// warned about.
const REACH_WITHIN: Duration = Duration::from_secs(3);
/// How long a `use_sim_time` run waits for its first `/clock`.
const CLOCK_WAIT: Duration = Duration::from_secs(30);
const DAY_US: i64 = 86_400_000_000;

pub struct LiveArgs {
    pub file: PathBuf,
    pub binding: PathBuf,
    pub config: rpl_vm::Config,
    /// `--start` was given: with sim time, it is kept, not taken from
    /// `/clock`.
    pub start_given: bool,
    /// Stop after this many ticks (`--for`, `--ticks`); else at Ctrl-C.
    pub ticks: Option<u64>,
    pub trace: Option<PathBuf>,
    pub trace_mcap: Option<PathBuf>,
    pub record: Option<PathBuf>,
    pub quiet: bool,
    pub style: Style,
}

/// Parses and checks the binding file against `module`.
pub fn load_binding(path: &Path, module: &Module) -> Result<Binding, i32> {
    let text = match super::read_input(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read binding `{}`: {e}", path.display());
            return Err(EXIT_USAGE);
        }
    };
    Binding::parse(&text, &path.display().to_string(), module).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_ERRORS
    })
}

/// The JSONL line for something the bridge dropped, or warns of.
fn problem_json(tick: u64, p: &Problem) -> String {
    let key = if p.is_warning() { "warning" } else { "dropped" };
    serde_json::json!({
        "tick": tick, "kind": "bridge", key: p.what, "topic": p.topic, "reason": p.reason,
    })
    .to_string()
}

pub fn run(program: rpl_vm::Verified, mut args: LiveArgs) -> i32 {
    let module = program.module().clone();
    let binding = match load_binding(&args.binding, &module) {
        Ok(b) => b,
        Err(code) => return code,
    };
    for out in args
        .trace
        .iter()
        .chain(&args.record)
        .chain(&args.trace_mcap)
    {
        if super::is_an_input(out, &[&args.file, &args.binding]) {
            eprintln!(
                "error: `{}` is an input of this run; choose another output",
                out.display()
            );
            return EXIT_USAGE;
        }
    }
    let mut bridge = match Bridge::open(&binding, &module) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_ERRORS;
        }
    };
    // Simulation time: ticks follow /clock, from its first reading, which
    // is also the run's start (its time of day) unless --start says.
    let sim = binding
        .session
        .use_sim_time
        .then(|| Arc::new(SimClock::new()));
    let mut sim_day_us = None;
    if let Some(c) = &sim {
        let c2 = c.clone();
        if let Err(e) = bridge.follow_clock(&binding, move |t| c2.advance(t)) {
            eprintln!("error: {e}");
            return EXIT_ERRORS;
        }
        eprintln!(
            "live: use_sim_time: waiting up to {} s for /clock",
            CLOCK_WAIT.as_secs()
        );
        let waited = std::time::Instant::now();
        let origin = loop {
            if let Some(o) = c.origin() {
                break o;
            }
            if waited.elapsed() >= CLOCK_WAIT {
                eprintln!(
                    "error: use_sim_time is on but no /clock message came within {} s (is the simulator running and publishing /clock?)",
                    CLOCK_WAIT.as_secs()
                );
                return EXIT_ERRORS;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        if !args.start_given {
            args.config.start_us = origin.rem_euclid(DAY_US);
        }
        sim_day_us = Some(origin - origin.rem_euclid(DAY_US));
    }
    let mut linker = rpl_vm::Linker::new();
    bridge.link(&binding, &module, &mut linker);
    let vm = match rpl_vm::Vm::new(program, linker, args.config.clone()) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_ERRORS;
        }
    };
    for w in vm.warnings() {
        eprintln!("warning: {w}");
    }
    let mut trace = match args.trace.as_deref().map(super::create_output).transpose() {
        Ok(f) => f.map(BufWriter::new),
        Err(code) => return code,
    };
    // The record: formatted on the tick thread, written by its own thread.
    let lost = Arc::new(AtomicU64::new(0));
    let records = Arc::new(AtomicU64::new(0));
    let mut builder = Runtime::builder(vm);
    if let Some(c) = &sim {
        builder = builder.clock(c.clone());
    }
    for s in &binding.sensors {
        if let Some(v) = &s.initial {
            builder = builder.initial(Input::Sensor(s.sensor, v.clone()));
        }
    }
    let mut writer = None;
    if let Some(p) = &args.record {
        let file = match super::create_output(p) {
            Ok(f) => f,
            Err(code) => return code,
        };
        let externs = (
            binding
                .publishes
                .iter()
                .map(|p| p.ext)
                .chain(binding.serves.iter().map(|s| s.reply))
                .chain(binding.action_servers.iter().flat_map(|a| {
                    std::iter::once(a.result.0).chain(a.feedback.as_ref().map(|f| f.0))
                }))
                .collect::<Vec<_>>(),
            binding
                .calls
                .iter()
                .map(|c| c.ext)
                .chain(binding.actions.iter().map(|a| a.ext))
                .collect::<Vec<_>>(),
        );
        let name = args.file.display().to_string();
        let Ok(mut rec) =
            rpl_harness::record::Recorder::start_live(Vec::new(), &name, &args.config, &externs)
        else {
            return EXIT_USAGE;
        };
        let (tx, rx) = bounded::<Vec<u8>>(RECORD_QUEUE);
        let _ = tx.try_send(std::mem::take(rec.writer()));
        let (lost2, records2) = (lost.clone(), records.clone());
        builder = builder.observe(move |vm, inputs| {
            if rec.tick_of(vm, inputs, &[]).is_ok() {
                records2.store(rec.records(), Ordering::Relaxed);
                let chunk = std::mem::take(rec.writer());
                if !chunk.is_empty() {
                    if let Err(TrySendError::Full(c) | TrySendError::Disconnected(c)) =
                        tx.try_send(chunk)
                    {
                        lost2.fetch_add(
                            c.iter().filter(|&&b| b == b'\n').count() as u64,
                            Ordering::Relaxed,
                        );
                    }
                }
            }
        });
        let path = p.clone();
        writer = Some(std::thread::spawn(
            move || -> std::io::Result<BufWriter<std::fs::File>> {
                let mut w = BufWriter::new(file);
                for chunk in rx {
                    w.write_all(&chunk)?;
                }
                let _ = path;
                Ok(w)
            },
        ));
    }
    let rt = match builder.spawn() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_ERRORS;
        }
    };
    let inputs = rt.inputs();
    let inbound = move |i| {
        inputs.send(i).map_err(|e| match e {
            rpl::runtime::SendError::Full(_) => "the input queue is full".to_owned(),
            rpl::runtime::SendError::Stopped(_) => "the run has stopped".to_owned(),
        })
    };
    if let Err(e) = bridge.start(&binding, inbound) {
        eprintln!("error: {e}");
        let _ = rt.shutdown();
        return EXIT_ERRORS;
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // A second Ctrl-C while shutting down is ignored: the record is
        // being finished.
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst)) {
            eprintln!("warning: Ctrl-C will not stop the run cleanly: {e}");
        }
    }
    eprintln!(
        "live: `{}` bound by `{}` (session {}), {} ms ticks{}; Ctrl-C stops",
        args.file.display(),
        args.binding.display(),
        bridge.zid(),
        args.config.period_us as f64 / 1000.0,
        if sim.is_some() { " of /clock time" } else { "" }
    );
    let start_us = args.config.start_us;
    // The UTC midnight of the run's day, in µs since the Unix epoch: tick
    // times on the wire (MCAP log times, /rosout stamps) are this plus the
    // run's virtual time.
    let day_us = sim_day_us.unwrap_or_else(|| {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as i64);
        now - now % DAY_US
    });
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut tally = Tally::default();
    let mut mcap = match &args.trace_mcap {
        Some(p) => match super::mcap_trace::open(
            p,
            (day_us + start_us) as u64 * 1000,
            args.config.period_us,
        ) {
            Ok(w) => Some(w),
            Err(code) => {
                let _ = rt.shutdown();
                return code;
            }
        },
        None => None,
    };
    let mut handle = |o: TickOutput,
                      tally: &mut Tally,
                      out: &mut dyn Write,
                      trace: &mut Option<BufWriter<std::fs::File>>| {
        bridge.call(&o.async_calls);
        bridge.notify("pause", &o.paused);
        bridge.notify("resume", &o.resumed);
        bridge.notify("cancel", &o.cancelled);
        tally.dropped_records += o.dropped_records;
        for (i, why) in &o.refused {
            eprintln!("warning: tick {}: the VM refused {i:?}: {why}", o.tick);
            tally.refused += 1;
        }
        for r in &o.records {
            match &r.body {
                Body::Event { .. } => tally.events += 1,
                Body::Fault { .. } => tally.faults += 1,
                Body::Log { text, .. } => {
                    bridge.rosout(day_us + start_us + r.t_us, &binding.session.node, text)
                }
                _ => {}
            }
            if let Some(t) = trace.as_mut() {
                let _ = writeln!(t, "{}", r.to_json(&module));
            }
            if let Some(m) = mcap.as_mut() {
                if let Err(e) = m.record(o.tick, &r.to_json(&module)) {
                    tally.mcap_error.get_or_insert(e);
                }
            }
            if !args.quiet {
                if let Some(line) = readable(r, &module, &args.style, start_us) {
                    let _ = writeln!(out, "{line}");
                }
            }
        }
        tally.last_tick = o.tick;
        for n in bridge.take_notes() {
            if let Some(t) = trace.as_mut() {
                let _ = writeln!(
                    t,
                    "{}",
                    if n.served {
                        serde_json::json!({"tick": o.tick, "kind": "bridge", "action": n.action, "id": n.ticket, "goal": n.status})
                    } else {
                        serde_json::json!({"tick": o.tick, "kind": "bridge", "action": n.action, "ticket": n.ticket, "goal": n.status})
                    }
                );
            }
            if !args.quiet {
                let whose = if n.served {
                    "served goal"
                } else {
                    "goal of call"
                };
                let _ = writeln!(
                    out,
                    "bridge: action `{}` {whose} {}: {}",
                    n.action, n.ticket, n.status
                );
            }
        }
        for p in bridge.take_problems() {
            if let Some(t) = trace.as_mut() {
                let _ = writeln!(t, "{}", problem_json(o.tick, &p));
            }
            if !args.quiet {
                let verb = if p.is_warning() {
                    "warning:"
                } else {
                    "dropped"
                };
                let _ = writeln!(
                    out,
                    "bridge: {verb} {} on `{}`: {}",
                    p.what, p.topic, p.reason
                );
            }
        }
    };
    let started = std::time::Instant::now();
    let mut reach_checked = false;
    loop {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        if !reach_checked && started.elapsed() >= REACH_WITHIN {
            reach_checked = true;
            if bridge.reached() == 0 {
                let why = format!(
                    "no zenoh router or peer reached {} s after the start (connect = {:?}): no message will flow until one is",
                    REACH_WITHIN.as_secs(),
                    binding.session.connect
                );
                eprintln!("warning: {why}");
                if let Some(t) = trace.as_mut() {
                    let _ = writeln!(
                        t,
                        "{}",
                        serde_json::json!({"tick": tally.last_tick, "kind": "bridge", "warning": "unreached", "reason": why})
                    );
                }
                tally.unreached = true;
            }
        }
        match rt.outputs().recv_timeout(Duration::from_millis(100)) {
            Ok(o) => {
                let done = args.ticks.is_some_and(|n| o.tick + 1 >= n);
                handle(o, &mut tally, &mut out, &mut trace);
                if done {
                    break;
                }
            }
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => {}
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
        }
        let _ = out.flush();
    }
    bridge.stop_receiving();
    let mut done = rt.shutdown();
    for o in std::mem::take(&mut done.unread) {
        handle(o, &mut tally, &mut out, &mut trace);
    }
    // Quitting ends every call still in flight: tell the far side.
    bridge.cancel_in_flight();
    let _ = out.flush();
    // The tick thread hands the VM back unless it panicked.
    let ticks = done
        .vm
        .as_ref()
        .map_or(tally.last_tick + 1, |v| v.tick_number());
    let counters = done.vm.as_ref().map(|v| v.counters().clone());
    let stats = done.stats;
    drop(done.vm); // the linker's publish closures go with it
    let bstats = bridge.stats();
    bridge.close();
    let mut code = EXIT_OK;
    if let Some(m) = mcap {
        if let Some(e) = tally.mcap_error.take().or_else(|| m.finish().err()) {
            eprintln!("error: cannot write the MCAP trace: {e}");
            code = EXIT_USAGE;
        }
    }
    if let (Some(w), Some(p)) = (writer, &args.record) {
        match w.join() {
            Ok(Ok(mut w)) => {
                let lost = lost.load(Ordering::Relaxed);
                let end = rpl_harness::record::live_end_line(
                    ticks,
                    records.load(Ordering::Relaxed),
                    lost,
                );
                if writeln!(w, "{end}").and_then(|()| w.flush()).is_err() {
                    eprintln!("error: cannot write the record `{}`", p.display());
                    code = EXIT_USAGE;
                }
                if lost > 0 {
                    eprintln!("error: the record `{}` lost {lost} lines (the disk fell behind); it will not replay", p.display());
                    code = EXIT_ERRORS;
                }
            }
            _ => {
                eprintln!("error: cannot write the record `{}`", p.display());
                code = EXIT_USAGE;
            }
        }
    }
    if let Some(mut t) = trace {
        if t.flush().is_err() {
            eprintln!("error: cannot write the trace");
            code = EXIT_USAGE;
        }
    }
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    eprintln!(
        "summary: {ticks} live ticks, {} events, {} faults; lateness p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} overruns",
        tally.events,
        tally.faults,
        ms(stats.lateness_p50),
        ms(stats.lateness_p99),
        ms(stats.lateness_max),
        stats.overruns
    );
    eprintln!("  bridge: {}", bridge_summary(&bstats));
    if tally.unreached {
        eprintln!(
            "  no zenoh router or peer was reached {} s after the start",
            REACH_WITHIN.as_secs()
        );
    }
    if tally.dropped_records > 0 {
        eprintln!(
            "  {} trace records dropped from the readable and JSONL traces (this reader fell behind; a --record has them all)",
            tally.dropped_records
        );
    }
    if tally.refused > 0 {
        eprintln!("  {} inputs refused by the VM", tally.refused);
    }
    for line in counters.iter().flat_map(|c| accounting(&module, c)) {
        eprintln!("  {line}");
    }
    code
}

#[derive(Default)]
struct Tally {
    events: u64,
    faults: u64,
    dropped_records: u64,
    refused: u64,
    last_tick: u64,
    mcap_error: Option<String>,
    /// No router or peer was reached [`REACH_WITHIN`] after the start.
    unreached: bool,
}

/// The bridge's counters, for the summary.
pub fn bridge_summary(b: &BridgeStats) -> String {
    format!(
        "{} messages received ({} bad, {} dropped at a full queue), {} published ({} dropped, {} failed), {} calls ({} replied, {} failed, {} late replies dropped), {} notices{}{}{}",
        b.received,
        b.bad_messages,
        b.inputs_dropped,
        b.published,
        b.publish_dropped,
        b.publish_failed,
        b.calls,
        b.replies,
        b.calls_failed,
        b.late_replies,
        b.notices,
        if b.clock_messages > 0 {
            format!(", {} /clock readings", b.clock_messages)
        } else {
            String::new()
        },
        if b.requests > 0 || b.answers_unknown > 0 {
            format!(
                ", {} requests served ({} answered, {} failed, {} answers to no request)",
                b.requests, b.answered, b.requests_failed, b.answers_unknown
            )
        } else {
            String::new()
        },
        if b.problems_unreported > 0 {
            format!(", {} problems not listed", b.problems_unreported)
        } else {
            String::new()
        }
    )
}

/// `--bag BAG --bind BINDING`: the bag's messages on bound topics become
/// the scenario's timed sensor values and events, at their log times from
/// the bag's first message. The run starts at the bag's time of day
/// (UTC) unless `--start` says, and lasts as long as the bag unless
/// `--for` or `--ticks` say. Returns the log time of tick 0 (ns since
/// the Unix epoch), for `--trace-mcap`.
pub fn bag_scenario(
    bag: &Path,
    bind: &Path,
    module: &Module,
    scenario: &mut rpl_harness::scenario::Scenario,
    start_given: bool,
) -> Result<u64, i32> {
    use rpl_harness::scenario::{Action, Length};
    const DAY_NS: u64 = 86_400_000_000_000;
    let binding = load_binding(bind, module)?;
    // A bag is read whole: bounded (4 GiB), and only a regular file.
    let bytes = match rpl_compiler::sources::read_bounded(bag, 4 << 30) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot read bag `{}`: {e}", bag.display());
            return Err(EXIT_USAGE);
        }
    };
    let b = match rpl_bridge::bag::read(&bytes, &binding) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: bag `{}`: {e}", bag.display());
            return Err(EXIT_ERRORS);
        }
    };
    for s in &binding.sensors {
        if let Some(v) = &s.initial {
            scenario.sensors.push((s.sensor, v.clone()));
        }
    }
    for (t, input) in &b.inputs {
        let at = (*t / 1000) as i64;
        let action = match input {
            Input::Sensor(s, v) => Action::Set(vec![(*s, v.clone())]),
            Input::Event(e, a) => Action::Emit(*e, a.clone()),
            Input::Complete(..) => continue,
        };
        scenario.at.push((at, action));
    }
    scenario.at.sort_by_key(|a| a.0);
    if !start_given {
        scenario.start_us = ((b.start_ns % DAY_NS) / 1000) as i64;
    }
    let span_us = ((b.end_ns - b.start_ns) / 1000) as i64;
    scenario.length = Length::For(span_us + scenario.period_us);
    eprintln!(
        "bag `{}`: {} inputs from {} s of log",
        bag.display(),
        b.inputs.len(),
        span_us as f64 / 1e6
    );
    for (topic, n) in &b.unbound {
        eprintln!("  not bound, skipped: `{topic}` ({n} messages)");
    }
    if let Some((topic, t, why)) = b.bad.first() {
        eprintln!(
            "warning: {} bag messages did not decode and were skipped; the first on `{topic}` at {:.3} s: {why}",
            b.bad.len(),
            *t as f64 / 1e9
        );
    }
    let day = b.start_ns - b.start_ns % DAY_NS;
    Ok(day + scenario.start_us as u64 * 1000)
}
