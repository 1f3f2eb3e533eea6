//! Record and replay.
//!
//! A record is a JSON Lines file: a header naming the program and the run's
//! configuration; for every tick with inputs, what the host gave the VM
//! (sensor values, injected events, async completions) and what scripted
//! sync externs returned; every trace record the run produced; a `mark`
//! line every 2^20 ticks; and an `end` line with the ticks run and the
//! trace records written. Replay checks the header and the end line agree
//! and the marks are all there (so a record cut short, or one whose header
//! lies about its length, is refused and replay's work is bounded by the
//! file), then feeds the same inputs to a fresh VM and checks that the
//! trace is the same, record for record, reporting the first divergence.

use rpl_bytecode::ids::{EventId, ExternId, SensorId};
use rpl_bytecode::Value;
use rpl_vm::{Config, LinkError, Linker, TickInputs, Verified, Vm};
use serde_json::{json, Value as Json};
use std::collections::{BTreeMap, VecDeque};
use std::fmt;
use std::sync::{Arc, Mutex};

/// The record format version. Format 2 added the `mark` and `end` lines,
/// so that a record cut short, or whose header lies about its length, is
/// refused rather than replayed for ever.
pub const FORMAT: u64 = 2;

/// A `mark` line every this many ticks: a record then holds at least one
/// line per `MARK_EVERY` ticks it claims, so replay's work is bounded by
/// the file's size.
pub const MARK_EVERY: u64 = 1 << 20;

/// The line written every [`MARK_EVERY`] ticks (at ticks `MARK_EVERY`,
/// `2 × MARK_EVERY`, …).
pub fn mark_line(tick: u64) -> String {
    json!({ "kind": "mark", "tick": tick }).to_string()
}

/// The last line of a record: how many ticks ran and trace records were
/// written.
pub fn end_line(ticks: u64, records: u64) -> String {
    json!({ "kind": "end", "tick": ticks, "ticks": ticks, "records": records }).to_string()
}

/// The end line of a live record, which also says how many of its lines
/// were lost because the writer fell behind (a record with losses is
/// refused by replay, not replayed wrong).
pub fn live_end_line(ticks: u64, records: u64, lost: u64) -> String {
    json!({ "kind": "end", "tick": ticks, "ticks": ticks, "records": records, "lost": lost })
        .to_string()
}

/// A value with its kind, exactly (floats by their bits).
pub fn value_json(v: &Value) -> Json {
    match v {
        Value::Int(i) => json!({ "i": i }),
        Value::Float(x) => json!({ "f": x.to_bits() }),
        Value::Str(s) => json!({ "s": s.as_str() }),
        Value::Agg(a) => json!({
            "a": a.items().iter().map(value_json).collect::<Vec<_>>(),
            "cap": a.cap(),
        }),
    }
}

fn json_value(j: &Json) -> Option<Value> {
    if let Some(items) = j.get("a").and_then(Json::as_array) {
        let cap = u16::try_from(j.get("cap")?.as_u64()?).ok()?;
        if items.len() > cap as usize {
            return None;
        }
        let items = items.iter().map(json_value).collect::<Option<Vec<_>>>()?;
        return Some(Value::Agg(rpl_bytecode::Agg::unmetered(items, cap)));
    }
    if let Some(i) = j.get("i").and_then(Json::as_i64) {
        return Some(Value::Int(i));
    }
    if let Some(b) = j.get("f").and_then(Json::as_u64) {
        return Some(Value::Float(f64::from_bits(b)));
    }
    j.get("s").and_then(Json::as_str).map(Value::from)
}

/// The header line. A live run does not know its length when it starts
/// (`ticks: None`): its header says `"live": true` and its end line is
/// the length.
pub fn header(
    program: &str,
    config: &Config,
    ticks: Option<u64>,
    scripted: &(Vec<ExternId>, Vec<ExternId>),
) -> String {
    let mut h = json!({
        "kind": "rpl-record",
        "format": FORMAT,
        "program": program,
        "period_us": config.period_us,
        "start_us": config.start_us,
        "slice": config.slice,
        "budget": config.budget,
        "tick_stats": config.tick_stats,
        "seed": config.seed,
        "limits": {
            "threads": config.limits.threads,
            "string_bytes": config.limits.string_bytes,
            "queued_events": config.limits.queued_events,
            "log_bytes": config.limits.log_bytes,
            "memory_bytes": config.limits.memory_bytes,
            "call_depth": config.limits.call_depth,
        },
        "bounded_budget": config.bounded_budget,
        "sync_externs": scripted.0.iter().map(|x| x.0).collect::<Vec<_>>(),
        "async_externs": scripted.1.iter().map(|x| x.0).collect::<Vec<_>>(),
    });
    match ticks {
        Some(t) => h["ticks"] = json!(t),
        None => h["live"] = json!(true),
    }
    h.to_string()
}

/// What a scripted sync extern (by index) gave a call: its result, or
/// the message of its failure.
pub type SyncResult = (ExternId, Result<Value, String>);

/// The inputs line of one tick, or `None` if it had none.
pub fn inputs_line(tick: u64, inputs: &TickInputs, sync: &[SyncResult]) -> Option<String> {
    if inputs.sensors.is_empty()
        && inputs.events.is_empty()
        && inputs.completions.is_empty()
        && sync.is_empty()
    {
        return None;
    }
    // A failure is `{"error": message}` where the value would be.
    let result = |r: &Result<Value, String>| match r {
        Ok(v) => value_json(v),
        Err(e) => json!({ "error": e }),
    };
    let completions: Vec<Json> = inputs
        .completions
        .iter()
        .map(|(t, r)| json!([t, result(r)]))
        .collect();
    Some(
        json!({
            "kind": "inputs",
            "tick": tick,
            "sensors": inputs.sensors.iter().map(|(s, v)| json!([s.0, value_json(v)])).collect::<Vec<_>>(),
            "events": inputs.events.iter().map(|(e, a)| json!([e.0, a.iter().map(value_json).collect::<Vec<_>>()])).collect::<Vec<_>>(),
            "completions": completions,
            "sync": sync.iter().map(|(x, r)| json!([x.0, result(r)])).collect::<Vec<_>>(),
        })
        .to_string(),
    )
}

/// One trace record of the recorded run.
pub fn out_line(tick: u64, record_json: &str) -> String {
    json!({ "kind": "out", "tick": tick, "record": record_json }).to_string()
}

/// Writes the record of a scenario run as it goes: the header, then per
/// tick its inputs, its trace records and the marks, then the end line.
/// The CLI's `--record` and the fuzzer's record round trip both use it.
pub struct Recorder<W: std::io::Write> {
    w: W,
    records: u64,
}

impl<W: std::io::Write> Recorder<W> {
    /// Writes the header of `runner`'s run of `program` (a name).
    ///
    /// # Errors
    /// The writer's.
    pub fn start(mut w: W, program: &str, runner: &crate::runner::Runner) -> std::io::Result<Self> {
        let h = header(
            program,
            runner.vm.config(),
            Some(runner.ticks()),
            &runner.scripted,
        );
        writeln!(w, "{h}")?;
        Ok(Recorder { w, records: 0 })
    }

    /// Writes the header of a live run of `program`, whose length is
    /// known only at its end; `externs` are the (sync, async) externs the
    /// host serves.
    ///
    /// # Errors
    /// The writer's.
    pub fn start_live(
        mut w: W,
        program: &str,
        config: &Config,
        externs: &(Vec<ExternId>, Vec<ExternId>),
    ) -> std::io::Result<Self> {
        writeln!(w, "{}", header(program, config, None, externs))?;
        Ok(Recorder { w, records: 0 })
    }

    /// Writes the tick `runner` has just run.
    ///
    /// # Errors
    /// The writer's.
    pub fn tick(&mut self, runner: &crate::runner::Runner) -> std::io::Result<()> {
        self.tick_of(&runner.vm, &runner.last_inputs, &runner.sync_results())
    }

    /// Writes the tick `vm` has just run on `inputs`, with what sync
    /// externs returned (those whose results the trace depends on).
    ///
    /// # Errors
    /// The writer's.
    pub fn tick_of(
        &mut self,
        vm: &Vm,
        inputs: &TickInputs,
        sync: &[SyncResult],
    ) -> std::io::Result<()> {
        let report = vm.last_report();
        let tick = report.tick;
        if let Some(line) = inputs_line(tick, inputs, sync) {
            writeln!(self.w, "{line}")?;
        }
        let module = vm.module();
        for r in report.records {
            writeln!(self.w, "{}", out_line(tick, &r.to_json(module)))?;
            self.records += 1;
        }
        let next = tick + 1;
        if next % MARK_EVERY == 0 {
            writeln!(self.w, "{}", mark_line(next))?;
        }
        Ok(())
    }

    /// Writes what ticks `from..to` leave in a record when each runs idle
    /// (no inputs, no records): the marks that fall among them.
    ///
    /// # Errors
    /// The writer's.
    pub fn idle(&mut self, from: u64, to: u64) -> std::io::Result<()> {
        // The marks of ticks from..to are at from+1..=to.
        let mut m = (from / MARK_EVERY + 1) * MARK_EVERY;
        while m <= to {
            writeln!(self.w, "{}", mark_line(m))?;
            m += MARK_EVERY;
        }
        Ok(())
    }

    /// The trace records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// The writer, to read what was written so far.
    pub fn get_ref(&self) -> &W {
        &self.w
    }

    /// The writer, for a caller that moves what was written elsewhere.
    pub fn writer(&mut self) -> &mut W {
        &mut self.w
    }

    /// Writes the end line, after `ticks` ticks, and gives the writer back.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self, ticks: u64) -> std::io::Result<W> {
        writeln!(self.w, "{}", end_line(ticks, self.records))?;
        self.w.flush()?;
        Ok(self.w)
    }
}

/// Runs `runner` to the end of its scenario and gives the run's record
/// (what `rpl run --record` writes): how `rpl debug` records a program's
/// run on a scenario before stepping it.
///
/// # Errors
/// The scenario's errors (`runner.errors`), as text.
pub fn record_run(runner: &mut crate::runner::Runner, program: &str) -> Result<String, String> {
    let io = |e: std::io::Error| e.to_string();
    let mut rec = Recorder::start(Vec::new(), program, runner).map_err(io)?;
    let total = runner.ticks();
    loop {
        // Idle ticks are jumped over, as `rpl run` does: the same record.
        let from = runner.vm.tick_number();
        let at = runner.advance_to(total);
        rec.idle(from, at).map_err(io)?;
        if at >= total {
            break;
        }
        runner.step();
        rec.tick(runner).map_err(io)?;
    }
    if let Some(e) = runner.errors.first() {
        return Err(e.to_string());
    }
    let bytes = rec.finish(total).map_err(io)?;
    String::from_utf8(bytes).map_err(|e| e.to_string())
}

/// A record read back.
#[derive(Clone)]
pub struct Record {
    /// The program file the run was made with, as named on the command line.
    pub program: String,
    /// The configuration of the run (period, budgets, limits).
    pub config: Config,
    /// The ticks the record holds.
    pub ticks: u64,
    sync_externs: Vec<ExternId>,
    async_externs: Vec<ExternId>,
    inputs: BTreeMap<u64, (TickInputs, Vec<SyncResult>)>,
    outs: Vec<(u64, String)>,
}

/// A problem with a record file, or a replay that diverged.
#[derive(Debug, PartialEq, Eq)]
pub enum ReplayError {
    /// The file is not a record: line and message.
    Format(usize, String),
    /// The program does not link as it did.
    Link(String),
    /// The replayed trace differs.
    Diverged {
        /// The tick where they first differ.
        tick: u64,
        /// The record's index within that tick.
        index: usize,
        /// What the record holds there (`None`: it had ended).
        recorded: Option<String>,
        /// What the replay produced there (`None`: it produced nothing more).
        replayed: Option<String>,
    },
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplayError::Format(line, m) => write!(f, "line {line}: {m}"),
            ReplayError::Link(m) => write!(f, "{m}"),
            ReplayError::Diverged {
                tick,
                index,
                recorded,
                replayed,
            } => {
                write!(f, "the replay diverges at tick {tick} (trace record {index}):\n  recorded: {}\n  replayed: {}", recorded.as_deref().unwrap_or("(nothing)"), replayed.as_deref().unwrap_or("(nothing)"))
            }
        }
    }
}

impl Record {
    /// Parses a record file.
    ///
    /// # Errors
    /// The first line that is not what the format says.
    pub fn parse(text: &str) -> Result<Record, ReplayError> {
        let mut lines = text.lines().enumerate();
        let bad = |n: usize, m: &str| ReplayError::Format(n + 1, m.to_owned());
        let (_, first) = lines.next().ok_or_else(|| bad(0, "empty file"))?;
        let h: Json = serde_json::from_str(first).map_err(|e| bad(0, &format!("not JSON: {e}")))?;
        if h.get("kind").and_then(Json::as_str) != Some("rpl-record") {
            return Err(bad(
                0,
                "not an RPL record (the first line must be its header)",
            ));
        }
        if h.get("format").and_then(Json::as_u64) != Some(FORMAT) {
            return Err(bad(
                0,
                &format!("unsupported record format (this build reads format {FORMAT})"),
            ));
        }
        let num = |k: &str| {
            h.get(k)
                .and_then(Json::as_i64)
                .ok_or_else(|| bad(0, &format!("header lacks `{k}`")))
        };
        let ids = |k: &str| -> Result<Vec<ExternId>, ReplayError> {
            h.get(k)
                .and_then(Json::as_array)
                .ok_or_else(|| bad(0, &format!("header lacks `{k}`")))?
                .iter()
                .map(|x| {
                    x.as_u64()
                        .map(|x| ExternId(x as u32))
                        .ok_or_else(|| bad(0, k))
                })
                .collect()
        };
        // Everything the trace depends on is in the header: the trace
        // settings (`tick_stats`) and the limits. Records written before
        // these keys existed ran with the defaults.
        let mut config = Config {
            period_us: num("period_us")?,
            start_us: num("start_us")?,
            slice: num("slice")? as u64,
            budget: num("budget")? as u64,
            ..Config::default()
        };
        match h.get("tick_stats") {
            None => {}
            Some(Json::Bool(b)) => config.tick_stats = *b,
            Some(_) => return Err(bad(0, "`tick_stats` must be true or false")),
        }
        if let Some(l) = h.get("limits") {
            let lim = |k: &str| {
                l.get(k)
                    .and_then(Json::as_u64)
                    .ok_or_else(|| bad(0, &format!("header `limits` lacks `{k}`")))
            };
            config.limits.threads = lim("threads")? as usize;
            config.limits.string_bytes = lim("string_bytes")? as usize;
            config.limits.queued_events = lim("queued_events")? as usize;
            config.limits.call_depth = u32::try_from(lim("call_depth")?)
                .map_err(|_| bad(0, "`limits.call_depth` is out of range"))?;
            // Records made before these limits existed ran with the
            // defaults.
            if l.get("log_bytes").is_some() {
                config.limits.log_bytes = lim("log_bytes")? as usize;
            }
            if l.get("memory_bytes").is_some() {
                config.limits.memory_bytes = lim("memory_bytes")? as usize;
            }
        }
        // Records made before `random()` ran with seed 0.
        match h.get("seed") {
            None => {}
            Some(v) => {
                config.seed = v
                    .as_u64()
                    .ok_or_else(|| bad(0, "`seed` must be a whole number"))?;
            }
        }
        match h.get("bounded_budget") {
            None => {}
            Some(v) => {
                config.bounded_budget = v
                    .as_u64()
                    .ok_or_else(|| bad(0, "`bounded_budget` must be a whole number"))?;
            }
        }
        // Every field the run depends on is checked here, so that a lying
        // header gives an error, not a run that never ends.
        let positive = |k: &str, v: i64| {
            if v < 1 {
                Err(bad(0, &format!("`{k}` must be at least 1, not {v}")))
            } else {
                Ok(v)
            }
        };
        positive("period_us", config.period_us)?;
        positive("slice", num("slice")?)?;
        positive("budget", num("budget")?)?;
        // The caps the CLI's flags have: a header asking for a budget of
        // 10^18 made `rpl replay` run on forever.
        config
            .check()
            .map_err(|why| bad(0, &format!("the header's configuration: {why}")))?;
        let live = h.get("live") == Some(&Json::Bool(true));
        // A live run's length is its end line's (checked there).
        let ticks = if live && h.get("ticks").is_none() {
            None
        } else {
            Some(u64::try_from(num("ticks")?).map_err(|_| bad(0, "`ticks` is negative"))?)
        };
        let period = config.period_us as i128;
        let fits = move |t: u64| (t as i128) * period <= i64::MAX as i128;
        if ticks.is_some_and(|t| !fits(t)) {
            return Err(bad(0, "`ticks` × `period_us` does not fit in virtual time"));
        }
        let mut rec = Record {
            program: h
                .get("program")
                .and_then(Json::as_str)
                .unwrap_or("")
                .to_owned(),
            ticks: ticks.unwrap_or(0),
            sync_externs: ids("sync_externs")?,
            async_externs: ids("async_externs")?,
            config,
            inputs: BTreeMap::new(),
            outs: Vec::new(),
        };
        let mut marks = 0u64;
        let mut end: Option<(usize, u64, u64)> = None;
        let mut end_lost: Option<u64> = None;
        for (n, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            if end.is_some() {
                return Err(bad(n, "a line after the `end` line"));
            }
            let j: Json =
                serde_json::from_str(line).map_err(|e| bad(n, &format!("not JSON: {e}")))?;
            let tick = j
                .get("tick")
                .and_then(Json::as_u64)
                .ok_or_else(|| bad(n, "no `tick`"))?;
            match j.get("kind").and_then(Json::as_str) {
                Some("out") => rec.outs.push((
                    tick,
                    j.get("record")
                        .and_then(Json::as_str)
                        .ok_or_else(|| bad(n, "no `record`"))?
                        .to_owned(),
                )),
                Some("inputs") => {
                    let arr = |k: &str| {
                        j.get(k)
                            .and_then(Json::as_array)
                            .cloned()
                            .unwrap_or_default()
                    };
                    let pair = |p: &Json| -> Option<(u64, Json)> {
                        Some((p.get(0)?.as_u64()?, p.get(1)?.clone()))
                    };
                    let mut inputs = TickInputs::default();
                    for p in arr("sensors") {
                        let (s, v) = pair(&p).ok_or_else(|| bad(n, "bad sensor entry"))?;
                        inputs.sensors.push((
                            SensorId(s as u32),
                            json_value(&v).ok_or_else(|| bad(n, "bad value"))?,
                        ));
                    }
                    for p in arr("events") {
                        let (e, args) = pair(&p).ok_or_else(|| bad(n, "bad event entry"))?;
                        let args = args
                            .as_array()
                            .ok_or_else(|| bad(n, "bad event arguments"))?
                            .iter()
                            .map(json_value)
                            .collect::<Option<Vec<_>>>()
                            .ok_or_else(|| bad(n, "bad value"))?;
                        inputs.events.push((EventId(e as u32), args));
                    }
                    let result = |v: &Json| match v.get("error").and_then(Json::as_str) {
                        Some(e) => Ok(Err(e.to_owned())),
                        None => json_value(v).map(Ok).ok_or_else(|| bad(n, "bad value")),
                    };
                    for p in arr("completions") {
                        let (t, v) = pair(&p).ok_or_else(|| bad(n, "bad completion entry"))?;
                        inputs.completions.push((t, result(&v)?));
                    }
                    let mut sync = Vec::new();
                    for p in arr("sync") {
                        let (x, v) = pair(&p).ok_or_else(|| bad(n, "bad extern result"))?;
                        sync.push((ExternId(x as u32), result(&v)?));
                    }
                    rec.inputs.insert(tick, (inputs, sync));
                }
                Some("mark") => {
                    marks += 1;
                    if tick != marks * MARK_EVERY {
                        return Err(bad(n, "a `mark` line out of place"));
                    }
                }
                Some("end") => {
                    let ticks = j.get("ticks").and_then(Json::as_u64);
                    let records = j.get("records").and_then(Json::as_u64);
                    let (Some(t), Some(r)) = (ticks, records) else {
                        return Err(bad(n, "an `end` line without `ticks` and `records`"));
                    };
                    end = Some((n, t, r));
                    end_lost = j.get("lost").and_then(Json::as_u64).filter(|&l| l > 0);
                }
                _ => return Err(bad(n, "unknown line kind")),
            }
        }
        let Some((n, ticks, records)) = end else {
            return Err(bad(
                text.lines().count().saturating_sub(1),
                "the record has no `end` line: it was cut short",
            ));
        };
        if live && h.get("ticks").is_none() {
            if !fits(ticks) {
                return Err(bad(n, "`ticks` × `period_us` does not fit in virtual time"));
            }
            rec.ticks = ticks;
        }
        if let Some(lost) = end_lost {
            return Err(bad(
                n,
                &format!("the run lost {lost} lines of its record (its writer fell behind): it cannot replay"),
            ));
        }
        if ticks != rec.ticks {
            return Err(bad(
                n,
                &format!("the header says {} ticks, the end line {ticks}", rec.ticks),
            ));
        }
        if records != rec.outs.len() as u64 {
            return Err(bad(
                n,
                &format!(
                    "the end line says {records} trace records, the file holds {}",
                    rec.outs.len()
                ),
            ));
        }
        if rec.ticks / MARK_EVERY != marks {
            return Err(bad(
                n,
                &format!(
                    "{} ticks need {} `mark` lines, the file holds {marks}",
                    rec.ticks,
                    rec.ticks / MARK_EVERY
                ),
            ));
        }
        Ok(rec)
    }

    /// Re-runs the record on `program` and compares the traces.
    ///
    /// # Errors
    /// The first divergence, or a program that does not link as it did.
    pub fn replay(&self, program: Verified) -> Result<(u64, usize), ReplayError> {
        let mut r = Replayer::new(self, program)?;
        loop {
            // Idle ticks are jumped over, as the run did, but never one
            // with a recorded line: that tick runs and is checked.
            let next_line = self.outs.get(r.checked).map_or(u64::MAX, |o| o.0);
            if r.advance_to(self, self.ticks.min(next_line)) >= self.ticks {
                break;
            }
            r.step(self)?;
        }
        r.finish(self)?;
        Ok((self.ticks, r.checked))
    }

    /// The trace records of tick `tick`, as the record holds them: JSON
    /// lines, in order.
    pub fn outs_of(&self, tick: u64) -> impl Iterator<Item = &str> {
        let first = self.outs.partition_point(|(t, _)| *t < tick);
        self.outs[first..]
            .iter()
            .take_while(move |(t, _)| *t == tick)
            .map(|(_, line)| line.as_str())
    }

    /// The first tick at or after `tick` whose inputs the record holds.
    pub fn next_input_tick(&self, tick: u64) -> Option<u64> {
        self.inputs.range(tick..).next().map(|(&t, _)| t)
    }
}

/// What the sync externs of a replay answer, in order, for the tick.
type SyncQueue = Arc<Mutex<VecDeque<SyncResult>>>;

/// A record being replayed tick by tick on a fresh VM, each tick's trace
/// checked against the record's: what `rpl replay` and `rpl debug` run.
pub struct Replayer {
    /// The VM the record's inputs go to.
    pub vm: Vm,
    queue: SyncQueue,
    /// The trace records checked so far.
    checked: usize,
}

impl Replayer {
    /// A VM for `program`, linked as the record's run was: its sync
    /// externs answer what the record says they returned.
    ///
    /// # Errors
    /// A program that does not link as the record's did.
    pub fn new(rec: &Record, program: Verified) -> Result<Replayer, ReplayError> {
        let (linker, queue) = Replayer::linker(rec, program.module())?;
        let vm = Vm::new(program, linker, rec.config.clone())
            .map_err(|e: LinkError| ReplayError::Link(e.to_string()))?;
        Ok(Replayer {
            vm,
            queue,
            checked: 0,
        })
    }

    /// A copy of this replay that goes on exactly as it would
    /// (`Vm::fork`): a debugger's checkpoint.
    ///
    /// # Errors
    /// A program that does not link as the record's did.
    pub fn fork(&self, rec: &Record) -> Result<Replayer, ReplayError> {
        let (linker, queue) = Replayer::linker(rec, self.vm.module())?;
        let vm = self
            .vm
            .fork(linker)
            .map_err(|e: LinkError| ReplayError::Link(e.to_string()))?;
        Ok(Replayer {
            vm,
            queue,
            checked: self.checked,
        })
    }

    /// A linker whose externs are the record's: async ones left to the
    /// replay, sync ones answering from the queue of what they returned.
    fn linker(
        rec: &Record,
        module: &rpl_bytecode::Module,
    ) -> Result<(Linker, SyncQueue), ReplayError> {
        let queue: SyncQueue = Arc::new(Mutex::new(VecDeque::new()));
        let mut linker = Linker::new();
        linker.allow_missing = true;
        for &x in &rec.async_externs {
            let d = module
                .externs
                .get(x.ix())
                .ok_or_else(|| ReplayError::Link(format!("the program has no extern {}", x.0)))?;
            linker.async_func(&d.name, &d.params, d.ret);
        }
        for &x in &rec.sync_externs {
            let d = module
                .externs
                .get(x.ix())
                .ok_or_else(|| ReplayError::Link(format!("the program has no extern {}", x.0)))?;
            let q = queue.clone();
            let zero = Value::zero_in(d.ret, &module.types);
            linker.func(&d.name, &d.params, d.ret, move |_| {
                let next = q.lock().ok().and_then(|mut q| q.pop_front());
                match next {
                    Some((ext, r)) if ext == x => r,
                    _ => Ok(zero.clone()),
                }
            });
        }
        Ok((linker, queue))
    }

    /// Jumps to `tick`, or to the first tick before it where the record
    /// or the VM has something to do (a run of idle ticks is the same
    /// jumped over as run); returns the tick reached, the next to run.
    pub fn advance_to(&mut self, rec: &Record, tick: u64) -> u64 {
        let now = self.vm.tick_number();
        let to = tick.min(rec.next_input_tick(now).unwrap_or(u64::MAX));
        let reached = self.vm.advance_to(to);
        // The records of the ticks jumped over are none.
        self.checked = rec.outs.partition_point(|(t, _)| *t < reached);
        reached
    }

    /// Runs the next tick on the record's inputs for it and checks its
    /// trace against the record's.
    ///
    /// # Errors
    /// The tick's first trace record that differs from the record's.
    pub fn step(&mut self, rec: &Record) -> Result<rpl_vm::TickReport<'_>, ReplayError> {
        let tick = self.vm.tick_number();
        let empty = (TickInputs::default(), Vec::new());
        let (inputs, sync) = rec.inputs.get(&tick).unwrap_or(&empty);
        if let Ok(mut q) = self.queue.lock() {
            q.clear();
            q.extend(sync.iter().cloned());
        }
        let index = self.checked;
        if let Err(e) = self.vm.tick(inputs) {
            return Err(ReplayError::Diverged {
                tick,
                index,
                recorded: None,
                replayed: Some(format!("the VM refused the recorded inputs: {e}")),
            });
        }
        let module = self.vm.module();
        let mut index = self.checked;
        for r in self.vm.last_report().records {
            let line = r.to_json(module);
            match rec.outs.get(index) {
                Some((t, recorded)) if *t == tick && *recorded == line => {}
                other => {
                    return Err(ReplayError::Diverged {
                        tick,
                        index,
                        recorded: other.map(|o| o.1.clone()),
                        replayed: Some(line),
                    });
                }
            }
            index += 1;
        }
        self.checked = index;
        Ok(self.vm.last_report())
    }

    /// Checks that the record holds no trace record the replay did not
    /// make.
    ///
    /// # Errors
    /// The first record the replay did not make.
    pub fn finish(&self, rec: &Record) -> Result<(), ReplayError> {
        match rec.outs.get(self.checked) {
            Some((tick, line)) => Err(ReplayError::Diverged {
                tick: *tick,
                index: self.checked,
                recorded: Some(line.clone()),
                replayed: None,
            }),
            None => Ok(()),
        }
    }
}

impl std::error::Error for ReplayError {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runner::Runner;
    use crate::scenario::Scenario;

    const SRC: &str = "
sensor level: float;
var seen: int = 0;
@Low [level] { when level < 0.5 { fire(); } }
$Count { loop { seen = seen + 1; wait 30ms; } }
#@Low { join $Count; }
";
    const SCENARIO: &str = "
[run]
period = \"10ms\"
for = \"1s\"
[sensors]
level = 1.0
[[at]]
t = \"200ms\"
set = { level = 0.2 }
";

    fn recorded() -> (Verified, Record, String) {
        let m = rpl_compiler::compile(SRC, "t.rpl")
            .expect("compiles")
            .module;
        let p = rpl_vm::verify(m).expect("verifies");
        let sc = Scenario::parse(SCENARIO, "t.toml", p.module()).expect("scenario");
        let mut runner = Runner::new(p.clone(), sc, Config::default()).expect("links");
        let text = record_run(&mut runner, "t.rpl").expect("runs");
        (p, Record::parse(&text).expect("reads"), text)
    }

    #[test]
    fn a_recorded_run_replays_and_its_lines_are_found_by_tick() {
        let (p, rec, text) = recorded();
        assert_eq!(rec.ticks, 100);
        assert_eq!(rec.replay(p).expect("replays").0, 100);
        // `outs_of` gives each tick's trace lines as the file has them.
        let lines: Vec<(u64, String)> = text
            .lines()
            .filter_map(|l| {
                let j: Json = serde_json::from_str(l).ok()?;
                (j["kind"] == "out")
                    .then(|| (j["tick"].as_u64().unwrap_or(0), j["record"].to_string()))
            })
            .collect();
        assert!(lines.len() > 10, "{text}");
        for t in [0, 20, 21, 23, 50, 99, 100] {
            let want: Vec<&str> = lines
                .iter()
                .filter(|l| l.0 == t)
                .map(|l| l.1.as_str())
                .collect();
            let got: Vec<&str> = rec.outs_of(t).collect();
            assert_eq!(got.len(), want.len(), "tick {t}");
        }
        assert!(
            rec.outs_of(20).any(|l| l.contains("\"Low\"")),
            "the detector fires at 200 ms"
        );
        assert_eq!(rec.next_input_tick(1), Some(20), "the timed change");
        assert_eq!(rec.next_input_tick(21), None);
    }

    #[test]
    fn a_replayer_jumps_idle_ticks_and_its_fork_goes_on_the_same() {
        let (p, rec, _) = recorded();
        let mut r = Replayer::new(&rec, p).expect("links");
        let mut lines = Vec::new();
        let mut fork: Option<Replayer> = None;
        loop {
            let at = r.advance_to(&rec, rec.ticks);
            if at >= rec.ticks {
                break;
            }
            if at == 23 {
                fork = Some(r.fork(&rec).expect("forks"));
            }
            let m = r.vm.module().clone();
            let report = r.step(&rec).expect("the same trace");
            lines.extend(report.records.iter().map(|x| (x.tick, x.to_json(&m))));
        }
        r.finish(&rec).expect("every recorded line made");
        assert!(
            lines.iter().all(|(t, _)| *t == 0 || *t >= 20),
            "idle ticks jumped"
        );
        let mut f = fork.expect("a fork at tick 23");
        loop {
            let at = f.advance_to(&rec, rec.ticks);
            if at >= rec.ticks {
                break;
            }
            f.step(&rec).expect("the fork replays the record too");
        }
        f.finish(&rec).expect("and makes every line after the fork");
        // The record replayed on another program diverges, saying where.
        let m = rpl_compiler::compile(&SRC.replace("30ms", "40ms"), "t.rpl")
            .expect("compiles")
            .module;
        let mut r = Replayer::new(&rec, rpl_vm::verify(m).expect("verifies")).expect("links");
        let mut err = None;
        for _ in 0..rec.ticks {
            if let Err(e) = r.step(&rec) {
                err = Some(e);
                break;
            }
        }
        match err {
            Some(ReplayError::Diverged { tick, .. }) => assert!(tick > 20, "at {tick}"),
            other => panic!("{other:?}"),
        }
    }
}
