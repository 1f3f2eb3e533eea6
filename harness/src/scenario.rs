//! Scenario files (`spec/scenario.md`): the simulated robot that drives
//! `rpl run` and the tests. Every error names the file, the key and the
//! line, and is found before anything runs.

use crate::toml_file::TomlText;
use rpl_bytecode::ids::{EventId, ExternId, SensorId};
use rpl_bytecode::{Module, Type, TypeDef, Value};
use std::collections::BTreeMap;

/// A scenario error: where and what (the type binding files use too).
pub type ScenarioError = crate::toml_file::FileError;

/// How long a run lasts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Length {
    /// A number of ticks.
    Ticks(u64),
    /// Microseconds of virtual time.
    For(i64),
}

/// A timed change, applied before the first tick at or after its time.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Set sensors (by index) to values.
    Set(Vec<(SensorId, Value)>),
    /// Inject an event (by index) with its values.
    Emit(EventId, Vec<Value>),
}

/// A linear change of a float sensor, sampled each tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Ramp {
    /// The sensor, by index.
    pub sensor: SensorId,
    /// The value at the start.
    pub from: f64,
    /// The value at the end.
    pub to: f64,
    /// When it starts.
    pub start_us: i64,
    /// When it ends (it holds `to` from then).
    pub end_us: i64,
}

/// What an extern does when no host provides it (`spec/scenario.md`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternScript {
    /// For async externs: how long a call takes.
    pub takes_us: Option<i64>,
    /// `takes_per_unit` and `unit_arg`: for async externs, this much more
    /// time per unit of the numeric argument at this index (its absolute
    /// value): `walk_to(5.0)` takes less than `walk_to(30.0)`.
    pub per_unit: Option<(usize, i64)>,
    /// Successive results; the last one repeats. Empty: the zero value.
    pub returns: Vec<Value>,
    /// `fail_calls`: the calls (counted from 1) that fail.
    pub fail_calls: Vec<u64>,
    /// `failure`: what a failing call says.
    pub failure: String,
    /// `[[externs.NAME.when]]`: answers for calls with these arguments;
    /// the first that matches wins.
    pub cases: Vec<ExternCase>,
}

/// `[[externs.NAME.when]]`: what a call with exactly these arguments gets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternCase {
    /// The arguments the call must have, all of them.
    pub args: Vec<Value>,
    /// How long it takes (async externs), instead of the extern's own.
    pub takes_us: Option<i64>,
    /// What it returns, instead of the extern's `returns`.
    pub returns: Option<Value>,
    /// It fails, with this message.
    pub fails: Option<String>,
}

/// What one scripted call gets.
#[derive(Clone, Debug, PartialEq)]
pub struct Answer {
    /// Its result, or its failure's message.
    pub result: Result<Value, String>,
    /// How long it takes (async externs; at least one tick).
    pub takes_us: i64,
}

/// The message of a failing call whose script gives no `failure`.
pub const DEFAULT_FAILURE: &str = "scripted failure";

impl ExternScript {
    /// The answer to call number `n` (from 0) of this extern, on `args`;
    /// `zero` is the result type's zero value, for a script without
    /// results.
    pub fn answer(&self, n: usize, args: &[Value], zero: Value) -> Answer {
        let case = self.cases.iter().find(|c| c.args == args);
        let result = match case.and_then(|c| c.fails.clone()) {
            Some(message) => Err(message),
            None if self.fail_calls.contains(&(n as u64 + 1)) => Err(self.failure.clone()),
            None => Ok(match case.and_then(|c| c.returns.clone()) {
                Some(v) => v,
                None => self
                    .returns
                    .get(n)
                    .or(self.returns.last())
                    .cloned()
                    .unwrap_or(zero),
            }),
        };
        let takes_us = match case.and_then(|c| c.takes_us) {
            Some(t) => t,
            None => {
                let extra = self.per_unit.map_or(0, |(i, each)| {
                    let units = match args.get(i) {
                        Some(Value::Int(x)) => x.unsigned_abs() as f64,
                        Some(Value::Float(x)) => x.abs(),
                        _ => 0.0,
                    };
                    // Saturates (`as` from f64); rounds to the microsecond.
                    (units * each as f64).round() as i64
                });
                self.takes_us.unwrap_or(0).saturating_add(extra)
            }
        };
        Answer { result, takes_us }
    }
}

/// `[limits]`: what the run may use. A key not given keeps the VM's
/// default (`rpl_vm::Config`, `rpl_vm::Limits`); `rpl run` flags of the
/// same names override the file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunLimits {
    /// Behaviours (green threads) the program may have.
    pub threads: Option<usize>,
    /// Behaviour instructions per tick, all behaviours together.
    pub budget: Option<u64>,
    /// Behaviour instructions per tick, one behaviour.
    pub slice: Option<u64>,
    /// Bytes of live strings.
    pub string_bytes: Option<usize>,
    /// Events `emit` may queue in one tick.
    pub queued_events: Option<usize>,
    /// Detector, handler and hook instructions per tick, all together.
    pub bounded_budget: Option<u64>,
    /// Bytes `log(...)` may write in one tick.
    pub log_bytes: Option<usize>,
    /// Bytes of strings and registers together.
    pub memory_bytes: Option<usize>,
}

impl RunLimits {
    /// The keys of `[limits]`, in the order the docs list them (the VM's
    /// own names, [`rpl_vm::Config::LIMIT_KEYS`]).
    pub const KEYS: [&'static str; 8] = rpl_vm::Config::LIMIT_KEYS;

    /// Each key with the value given, if one was.
    fn given(&self) -> [(&'static str, Option<u64>); 8] {
        let z = |n: Option<usize>| n.map(|n| n as u64);
        [
            ("threads", z(self.threads)),
            ("budget", self.budget),
            ("slice", self.slice),
            ("string_bytes", z(self.string_bytes)),
            ("queued_events", z(self.queued_events)),
            ("bounded_budget", self.bounded_budget),
            ("log_bytes", z(self.log_bytes)),
            ("memory_bytes", z(self.memory_bytes)),
        ]
    }

    /// Sets `key` (one of [`RunLimits::KEYS`]) to `n`.
    pub fn set(&mut self, key: &str, n: u64) -> bool {
        match key {
            "threads" => self.threads = Some(n as usize),
            "budget" => self.budget = Some(n),
            "slice" => self.slice = Some(n),
            "string_bytes" => self.string_bytes = Some(n as usize),
            "queued_events" => self.queued_events = Some(n as usize),
            "bounded_budget" => self.bounded_budget = Some(n),
            "log_bytes" => self.log_bytes = Some(n as usize),
            "memory_bytes" => self.memory_bytes = Some(n as usize),
            _ => return false,
        }
        true
    }

    /// Writes the limits given into `config`.
    pub fn apply(&self, config: &mut rpl_vm::Config) {
        for (key, n) in self.given() {
            if let Some(n) = n {
                config.set_limit(key, n);
            }
        }
    }

    /// The limits of `over` where it gives one, else these (flags over the
    /// file).
    pub fn overridden_by(&self, over: &RunLimits) -> RunLimits {
        RunLimits {
            threads: over.threads.or(self.threads),
            budget: over.budget.or(self.budget),
            slice: over.slice.or(self.slice),
            string_bytes: over.string_bytes.or(self.string_bytes),
            queued_events: over.queued_events.or(self.queued_events),
            bounded_budget: over.bounded_budget.or(self.bounded_budget),
            log_bytes: over.log_bytes.or(self.log_bytes),
            memory_bytes: over.memory_bytes.or(self.memory_bytes),
        }
    }
}

/// A parsed, checked scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The tick period in microseconds.
    pub period_us: i64,
    /// The time of day the run starts at, in microseconds.
    pub start_us: i64,
    /// How long the run is.
    pub length: Length,
    /// Values at tick 0.
    pub sensors: Vec<(SensorId, Value)>,
    /// Sorted by time, then file order.
    pub at: Vec<(i64, Action)>,
    /// For each of `at`, where the file gives it: its index among the
    /// `[[at]]` entries and the line of its `t`.
    pub at_origin: Vec<(usize, usize)>,
    /// Sensor ramps, in file order.
    pub ramps: Vec<Ramp>,
    /// By extern index.
    pub externs: BTreeMap<ExternId, ExternScript>,
    /// The `[limits]` section.
    pub limits: RunLimits,
    /// `[run] seed`: the seed of `random()` (default 0).
    pub seed: u64,
    /// `[run] date`: the run's day, in days since 1970-01-01 (default
    /// [`DEFAULT_DATE`]). Only time stamps outside the VM use it (MCAP log
    /// times); the program sees time of day only.
    pub date_days: i64,
}

/// The day a scenario without `[run] date` runs on: 2000-01-01, so that
/// MCAP traces of offline runs are not stamped 1970.
pub const DEFAULT_DATE: &str = "2000-01-01";
const DEFAULT_DATE_DAYS: i64 = 10_957;

/// Days since 1970-01-01 of a `YYYY-MM-DD` date in the proleptic Gregorian
/// calendar, years 1970 to 9999; `None` for anything else.
pub fn parse_date(s: &str) -> Option<i64> {
    let b = s.as_bytes();
    if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
        return None;
    }
    let num = |r: std::ops::Range<usize>| -> Option<i64> {
        s.get(r)?.bytes().try_fold(0i64, |n, c| {
            c.is_ascii_digit().then(|| n * 10 + i64::from(c - b'0'))
        })
    };
    let (y, m, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let month_days = [
        31,
        if leap { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if !(1970..=9999).contains(&y)
        || !(1..=12).contains(&m)
        || d < 1
        || d > month_days[(m - 1) as usize]
    {
        return None;
    }
    // Days from civil (Howard Hinnant's algorithm), exact for these years.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    Some(era * 146_097 + doe - 719_468)
}

impl Scenario {
    /// The defaults (`spec/scenario.md`) when there is no scenario file: 10 ms
    /// ticks from 00:00, for one hour of virtual time.
    pub fn defaults() -> Scenario {
        Scenario {
            period_us: 10_000,
            start_us: 0,
            length: Length::For(3_600_000_000),
            sensors: Vec::new(),
            at: Vec::new(),
            at_origin: Vec::new(),
            ramps: Vec::new(),
            externs: BTreeMap::new(),
            limits: RunLimits::default(),
            seed: 0,
            date_days: DEFAULT_DATE_DAYS,
        }
    }

    /// The `[[at]]` entries that come after the end of a run of `ticks`
    /// ticks, which never happen: their index in the file, line and time.
    pub fn after_the_end(&self, ticks: u64) -> Vec<(usize, usize, i64)> {
        let period = self.period_us.max(1) as u64;
        self.at
            .iter()
            .zip(&self.at_origin)
            .filter(|((t, _), _)| (t.max(&0).unsigned_abs()).div_ceil(period) >= ticks)
            .map(|((t, _), (i, line))| (*i, *line, *t))
            .collect()
    }

    /// The number of ticks the run lasts.
    pub fn ticks(&self) -> u64 {
        match self.length {
            Length::Ticks(n) => n,
            // A period below 1 µs is the VM's error to report (the field
            // is public); here it must not divide by zero.
            Length::For(us) => (us.max(0) as u64).div_ceil(self.period_us.max(1) as u64),
        }
    }

    /// Parses `text` (from `file`) against `module`'s sensors, events and
    /// externs.
    ///
    /// # Errors
    /// The first problem, with its line and key.
    pub fn parse(text: &str, file: &str, module: &Module) -> Result<Scenario, ScenarioError> {
        let spans = Spans::of(text);
        Parser {
            src: TomlText::new(file, text),
            module,
            spans,
        }
        .parse()
    }
}

/// "a" or "an" before `word`.
pub fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u', 'A', 'E', 'I', 'O', 'U']) {
        "an"
    } else {
        "a"
    }
}

/// "it has: a, b", or "it has none".
fn it_has(names: &[&str]) -> String {
    if names.is_empty() {
        "it has none".to_owned()
    } else {
        format!("it has: {}", names.join(", "))
    }
}

/// Parses `500ms`, `90s`, `1h10s`, `1h2min`, `1.5s` into microseconds.
pub fn parse_duration(s: &str) -> Option<i64> {
    rpl_bytecode::duration::parse(s.trim())
}

/// Parses `HH:MM` or `HH:MM:SS` into microseconds since midnight.
pub fn parse_time_of_day(s: &str) -> Option<i64> {
    let parts: Vec<&str> = s.split(':').collect();
    if !(2..=3).contains(&parts.len())
        || parts
            .iter()
            .any(|p| p.len() != 2 || !p.bytes().all(|b| b.is_ascii_digit()))
    {
        return None;
    }
    let n: Vec<i64> = parts.iter().map(|p| p.parse().unwrap_or(99)).collect();
    let (h, m, sec) = (n[0], n[1], n.get(2).copied().unwrap_or(0));
    (h < 24 && m < 60 && sec < 60).then_some(((h * 60 + m) * 60 + sec) * 1_000_000)
}

struct Parser<'a> {
    src: TomlText<'a>,
    module: &'a Module,
    spans: Spans,
}

/// Where each key of the file starts, by its path (`run.period`,
/// `at[3].set.battery`, `externs.walk_to.returns[1]`), from the `toml`
/// crate's spans: the one source of error lines.
struct Spans(BTreeMap<String, usize>);

impl Spans {
    /// The spans of `text`'s keys; none if it is not TOML (the parse
    /// reports that, with the error's own span).
    fn of(text: &str) -> Spans {
        let mut map = BTreeMap::new();
        if let Ok(doc) = toml::de::DeTable::parse(text) {
            Self::walk_table(doc.get_ref(), "", &mut map);
        }
        Spans(map)
    }

    fn walk_table(t: &toml::de::DeTable<'_>, path: &str, map: &mut BTreeMap<String, usize>) {
        for (k, v) in t {
            let here = if path.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{path}.{}", k.get_ref())
            };
            map.insert(here.clone(), k.span().start);
            Self::walk_value(v.get_ref(), &here, map);
        }
    }

    fn walk_value(v: &toml::de::DeValue<'_>, path: &str, map: &mut BTreeMap<String, usize>) {
        match v {
            toml::de::DeValue::Table(t) => Self::walk_table(t, path, map),
            toml::de::DeValue::Array(a) => {
                for (i, item) in a.iter().enumerate() {
                    let here = format!("{path}[{i}]");
                    map.insert(here.clone(), item.span().start);
                    Self::walk_value(item.get_ref(), &here, map);
                }
            }
            _ => {}
        }
    }

    /// The offset of `key`, or of the nearest enclosing key the file
    /// spells out (0 for none).
    fn offset(&self, key: &str) -> usize {
        let mut k = key;
        loop {
            if let Some(&at) = self.0.get(k) {
                return at;
            }
            match k.rfind(['.', '[']) {
                Some(cut) => k = &k[..cut],
                None => return 0,
            }
        }
    }
}

type Table = toml::Table;

impl Parser<'_> {
    /// An error at `key` (a path: `at[3].set.battery`), on the line of
    /// that key in the file, or of the nearest enclosing key that has one.
    fn err(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        self.src.err(self.spans.offset(key), key, message)
    }

    fn parse(&self) -> Result<Scenario, ScenarioError> {
        let table: Table = toml::from_str(self.src.text).map_err(|e| self.src.not_toml(&e))?;
        let mut sc = Scenario::defaults();
        for (key, value) in &table {
            match key.as_str() {
                "run" | "sensors" | "externs" | "limits" => {
                    if !value.is_table() {
                        return Err(self.err(key, "must be a table"));
                    }
                }
                "at" | "ramp" => {
                    if !value.is_array() {
                        return Err(self.err(key, format!("must be an array of tables: write [[{key}]]")));
                    }
                }
                _ => return Err(self.err(key, "unknown key (the sections are [run], [limits], [sensors], [[at]], [[ramp]] and [externs.NAME])")),
            }
        }
        if let Some(run) = table.get("run").and_then(|v| v.as_table()) {
            self.run(run, &mut sc)?;
        }
        if let Some(limits) = table.get("limits").and_then(|v| v.as_table()) {
            for (key, v) in limits {
                let full = format!("limits.{key}");
                let n = v
                    .as_integer()
                    .filter(|n| *n > 0)
                    .ok_or_else(|| self.err(&full, "must be a positive integer"))?;
                if !sc.limits.set(key, n as u64) {
                    return Err(self.err(
                        &full,
                        format!("unknown key (limits takes {})", RunLimits::KEYS.join(", ")),
                    ));
                }
            }
        }
        if let Some(sensors) = table.get("sensors").and_then(|v| v.as_table()) {
            for (name, v) in sensors {
                let (s, value) = self.sensor_value(name, v, &format!("sensors.{name}"))?;
                sc.sensors.push((s, value));
            }
        }
        if let Some(list) = table.get("at").and_then(|v| v.as_array()) {
            self.timed(list, &mut sc)?;
        }
        if let Some(list) = table.get("ramp").and_then(|v| v.as_array()) {
            self.ramps(list, &mut sc)?;
        }
        if let Some(externs) = table.get("externs").and_then(|v| v.as_table()) {
            self.externs(externs, &mut sc)?;
        }
        Ok(sc)
    }

    fn string<'v>(&self, v: &'v toml::Value, key: &str) -> Result<&'v str, ScenarioError> {
        v.as_str()
            .ok_or_else(|| self.err(key, format!("must be a string, not {}", v.type_str())))
    }

    fn duration(&self, v: &toml::Value, key: &str) -> Result<i64, ScenarioError> {
        let s = self.string(v, key)?;
        parse_duration(s).ok_or_else(|| self.err(key, format!("`{s}` is not a duration (write number-unit pairs, largest unit first, units h min s ms us: \"500ms\", \"1h10s\")")))
    }

    fn run(&self, run: &Table, sc: &mut Scenario) -> Result<(), ScenarioError> {
        for (key, v) in run {
            let full = format!("run.{key}");
            match key.as_str() {
                "period" => {
                    let p = self.duration(v, &full)?;
                    if p <= 0 {
                        return Err(self.err(&full, "the period must be longer than zero"));
                    }
                    sc.period_us = p;
                }
                "start" => {
                    let s = self.string(v, &full)?;
                    sc.start_us = parse_time_of_day(s).ok_or_else(|| {
                        self.err(
                            &full,
                            format!("`{s}` is not a time of day (HH:MM or HH:MM:SS)"),
                        )
                    })?;
                }
                "for" => sc.length = Length::For(self.duration(v, &full)?),
                "ticks" => {
                    let n = v
                        .as_integer()
                        .filter(|n| *n >= 0)
                        .ok_or_else(|| self.err(&full, "must be a non-negative integer"))?;
                    sc.length = Length::Ticks(n as u64);
                }
                "seed" => {
                    let n = v
                        .as_integer()
                        .filter(|n| *n >= 0)
                        .ok_or_else(|| self.err(&full, "must be a non-negative integer"))?;
                    sc.seed = n as u64;
                }
                "date" => {
                    let d = self.string(v, &full)?;
                    sc.date_days = parse_date(d).ok_or_else(|| {
                        self.err(
                            &full,
                            format!("`{d}` is not a date (YYYY-MM-DD, 1970 to 9999)"),
                        )
                    })?;
                }
                _ => {
                    return Err(self.err(
                        &full,
                        "unknown key (run takes period, start, date, seed, and for or ticks)",
                    ))
                }
            }
        }
        if run.contains_key("for") && run.contains_key("ticks") {
            return Err(self.err("run.ticks", "give `for` or `ticks`, not both"));
        }
        // Virtual time is microseconds in an i64: a run it cannot hold is
        // refused here, with the key, rather than overflowing later.
        if let Length::Ticks(n) = sc.length {
            if (n as i128) * (sc.period_us as i128) > i64::MAX as i128 {
                return Err(self.err(
                    "run.ticks",
                    "ticks × period does not fit in virtual time (about 292,000 years)",
                ));
            }
        }
        Ok(())
    }

    fn sensor_value(
        &self,
        name: &str,
        v: &toml::Value,
        key: &str,
    ) -> Result<(SensorId, Value), ScenarioError> {
        let Some(s) = self.module.sensors.iter().position(|x| x.name == name) else {
            let names: Vec<&str> = self
                .module
                .sensors
                .iter()
                .map(|x| x.name.as_str())
                .collect();
            return Err(self.err(
                key,
                format!("the program has no sensor `{name}` ({})", it_has(&names)),
            ));
        };
        let ty = self.module.sensors[s].ty;
        Ok((SensorId(s as u32), self.value(v, ty, key)?))
    }

    /// A TOML value as an RPL value of type `ty`.
    fn value(&self, v: &toml::Value, ty: Type, key: &str) -> Result<Value, ScenarioError> {
        let types = &self.module.types;
        let shown = rpl_bytecode::type_name(types, ty);
        let bad = || {
            self.err(
                key,
                format!(
                    "expected {} {shown}, found {}",
                    article(&shown),
                    v.type_str()
                ),
            )
        };
        let def = ty.def().and_then(|i| types.get(i as usize));
        Ok(match (ty, v) {
            (Type::Int, toml::Value::Integer(i)) => Value::Int(*i),
            (Type::Float, toml::Value::Float(x)) => Value::Float(*x),
            (Type::Float, toml::Value::Integer(i)) => Value::Float(*i as f64),
            (Type::Bool, toml::Value::Boolean(b)) => Value::Int(*b as i64),
            (Type::String, toml::Value::String(s)) => Value::from(s.as_str()),
            (Type::Duration, toml::Value::String(_)) => Value::Int(self.duration(v, key)?),
            // An enum by its variant's name: "Patrol".
            (Type::Enum(_), toml::Value::String(name)) => {
                let Some(TypeDef::Enum { variants, .. }) = def else {
                    return Err(bad());
                };
                match variants.iter().position(|x| x == name) {
                    Some(i) => Value::Int(i as i64),
                    None => {
                        return Err(self.err(
                            key,
                            format!(
                                "`{name}` is not a variant of {shown} ({})",
                                it_has(&variants.iter().map(String::as_str).collect::<Vec<_>>())
                            ),
                        ))
                    }
                }
            }
            // A record as an inline table that gives every field once.
            (Type::Record(_), toml::Value::Table(t)) => {
                let Some(TypeDef::Record { fields, .. }) = def else {
                    return Err(bad());
                };
                if let Some(extra) = t.keys().find(|k| !fields.iter().any(|f| &f.0 == *k)) {
                    return Err(self.err(key, format!("{shown} has no field `{extra}`")));
                }
                let mut items = Vec::with_capacity(fields.len());
                for (f, ft) in fields {
                    let Some(fv) = t.get(f) else {
                        return Err(self.err(key, format!("{shown} needs its field `{f}`")));
                    };
                    items.push(self.value(fv, *ft, &format!("{key}.{f}"))?);
                }
                Value::Agg(rpl_bytecode::Agg::unmetered(items, fields.len() as u16))
            }
            // A list as an array of at most its capacity.
            (Type::List(_), toml::Value::Array(a)) => {
                let Some(TypeDef::List { elem, cap }) = def else {
                    return Err(bad());
                };
                if a.len() > *cap as usize {
                    return Err(self.err(key, format!("{} items do not fit {shown}", a.len())));
                }
                let items = a
                    .iter()
                    .enumerate()
                    .map(|(i, x)| self.value(x, *elem, &format!("{key}[{i}]")))
                    .collect::<Result<Vec<_>, _>>()?;
                Value::Agg(rpl_bytecode::Agg::unmetered(items, *cap))
            }
            _ => return Err(bad()),
        })
    }

    fn timed(&self, list: &[toml::Value], sc: &mut Scenario) -> Result<(), ScenarioError> {
        for (i, entry) in list.iter().enumerate() {
            let key = format!("at[{i}]");
            let Some(t) = entry.as_table() else {
                return Err(self.err(&key, "must be a table"));
            };
            for k in t.keys() {
                if !["t", "set", "emit", "args"].contains(&k.as_str()) {
                    return Err(self.err(
                        &format!("{key}.{k}"),
                        "unknown key ([[at]] takes t, and set or emit with args)",
                    ));
                }
            }
            let time = self.duration(
                t.get("t").ok_or_else(|| self.err(&key, "needs `t`"))?,
                &format!("{key}.t"),
            )?;
            match (t.get("set"), t.get("emit")) {
                (Some(set), None) => {
                    if t.contains_key("args") {
                        return Err(self.err(&format!("{key}.args"), "`args` goes with `emit`"));
                    }
                    let table = set.as_table().ok_or_else(|| {
                        self.err(
                            &format!("{key}.set"),
                            "must be an inline table: set = { name = value }",
                        )
                    })?;
                    let mut values = Vec::new();
                    for (name, v) in table {
                        values.push(self.sensor_value(name, v, &format!("{key}.set.{name}"))?);
                    }
                    sc.at.push((time, Action::Set(values)));
                    sc.at_origin
                        .push((i, self.src.line(self.spans.offset(&format!("{key}.t")))));
                }
                (None, Some(emit)) => {
                    let ek = format!("{key}.emit");
                    let name = self.string(emit, &ek)?;
                    let name = name.strip_prefix('@').unwrap_or(name);
                    let Some(e) = self.module.events.iter().position(|x| x.name == name) else {
                        return Err(self.err(&ek, format!("the program has no event `@{name}`")));
                    };
                    let outputs = &self.module.events[e].outputs;
                    let args = match t.get("args") {
                        Some(a) => a
                            .as_array()
                            .ok_or_else(|| self.err(&format!("{key}.args"), "must be an array"))?
                            .clone(),
                        None => Vec::new(),
                    };
                    if args.len() != outputs.len() {
                        return Err(self.err(
                            &format!("{key}.args"),
                            format!(
                                "`@{name}` carries {} value(s), {} given",
                                outputs.len(),
                                args.len()
                            ),
                        ));
                    }
                    let mut values = Vec::new();
                    for (j, (a, o)) in args.iter().zip(outputs).enumerate() {
                        values.push(self.value(a, o.1, &format!("{key}.args[{j}]"))?);
                    }
                    sc.at.push((time, Action::Emit(EventId(e as u32), values)));
                    sc.at_origin
                        .push((i, self.src.line(self.spans.offset(&format!("{key}.t")))));
                }
                _ => return Err(self.err(&key, "needs either `set` or `emit`")),
            }
        }
        // Stable: entries at the same time keep their file order.
        let mut both: Vec<_> = sc.at.drain(..).zip(sc.at_origin.drain(..)).collect();
        both.sort_by_key(|((t, _), _)| *t);
        (sc.at, sc.at_origin) = both.into_iter().unzip();
        Ok(())
    }

    fn ramps(&self, list: &[toml::Value], sc: &mut Scenario) -> Result<(), ScenarioError> {
        for (i, entry) in list.iter().enumerate() {
            let key = format!("ramp[{i}]");
            let Some(t) = entry.as_table() else {
                return Err(self.err(&key, "must be a table"));
            };
            for k in t.keys() {
                if !["sensor", "from", "to", "start", "end"].contains(&k.as_str()) {
                    return Err(self.err(
                        &format!("{key}.{k}"),
                        "unknown key ([[ramp]] takes sensor, from, to, start, end)",
                    ));
                }
            }
            let need = |k: &str| {
                t.get(k)
                    .ok_or_else(|| self.err(&key, format!("needs `{k}`")))
            };
            let name = self.string(need("sensor")?, &format!("{key}.sensor"))?;
            let Some(s) = self.module.sensors.iter().position(|x| x.name == name) else {
                return Err(self.err(
                    &format!("{key}.sensor"),
                    format!("the program has no sensor `{name}`"),
                ));
            };
            if self.module.sensors[s].ty != Type::Float {
                return Err(self.err(
                    &format!("{key}.sensor"),
                    format!(
                        "`{name}` is a {}; only float sensors ramp",
                        self.module.sensors[s].ty
                    ),
                ));
            }
            let num = |k: &str| -> Result<f64, ScenarioError> {
                match need(k)? {
                    toml::Value::Float(x) => Ok(*x),
                    toml::Value::Integer(i) => Ok(*i as f64),
                    v => Err(self.err(
                        &format!("{key}.{k}"),
                        format!("must be a number, not {}", v.type_str()),
                    )),
                }
            };
            let (from, to) = (num("from")?, num("to")?);
            let start_us = self.duration(need("start")?, &format!("{key}.start"))?;
            let end_us = self.duration(need("end")?, &format!("{key}.end"))?;
            if end_us < start_us {
                return Err(self.err(&format!("{key}.end"), "ends before it starts"));
            }
            sc.ramps.push(Ramp {
                sensor: SensorId(s as u32),
                from,
                to,
                start_us,
                end_us,
            });
        }
        Ok(())
    }

    fn externs(&self, externs: &Table, sc: &mut Scenario) -> Result<(), ScenarioError> {
        for (name, v) in externs {
            let section = format!("externs.{name}");
            let Some(x) = self.module.externs.iter().position(|e| e.name == *name) else {
                return Err(self.err(&section, format!("the program has no extern `{name}`")));
            };
            let def = &self.module.externs[x];
            let Some(t) = v.as_table() else {
                return Err(self.err(&section, "must be a table"));
            };
            let mut script = ExternScript {
                failure: DEFAULT_FAILURE.to_owned(),
                ..ExternScript::default()
            };
            let mut unit_arg = None;
            for (k, v) in t {
                let key = format!("{section}.{k}");
                let only_async = |what: &str| {
                    self.err(
                        &key,
                        format!("`{name}` is not async; only async externs {what}"),
                    )
                };
                match k.as_str() {
                    "takes" if def.is_async => script.takes_us = Some(self.duration(v, &key)?),
                    "takes" => return Err(only_async("take time")),
                    "takes_per_unit" if def.is_async => {
                        script.per_unit = Some((0, self.duration(v, &key)?));
                    }
                    "takes_per_unit" => return Err(only_async("take time")),
                    "unit_arg" => {
                        let i = v
                            .as_integer()
                            .filter(|i| *i >= 0)
                            .ok_or_else(|| self.err(&key, "must be a non-negative integer"))?
                            as usize;
                        match def.params.get(i) {
                            Some(Type::Int | Type::Float) => unit_arg = Some(i),
                            Some(other) => {
                                return Err(self.err(
                                    &key,
                                    format!("argument {i} of `{name}` is a {other}, not a number"),
                                ))
                            }
                            None => {
                                return Err(self.err(
                                    &key,
                                    format!("`{name}` takes {} argument(s)", def.params.len()),
                                ))
                            }
                        }
                    }
                    "returns" if def.ret == Type::Unit => {
                        return Err(self.err(&key, format!("`{name}` returns nothing")));
                    }
                    "returns" => {
                        let items: Vec<toml::Value> = match v {
                            toml::Value::Array(a) => a.clone(),
                            other => vec![other.clone()],
                        };
                        for (j, item) in items.iter().enumerate() {
                            script
                                .returns
                                .push(self.value(item, def.ret, &format!("{key}[{j}]"))?);
                        }
                    }
                    "fail_calls" => {
                        let a = v.as_array().ok_or_else(|| {
                            self.err(&key, "must be an array of call numbers, from 1")
                        })?;
                        for (j, n) in a.iter().enumerate() {
                            let n = n.as_integer().filter(|n| *n >= 1).ok_or_else(|| {
                                self.err(&format!("{key}[{j}]"), "must be a call number, from 1")
                            })?;
                            script.fail_calls.push(n as u64);
                        }
                    }
                    "failure" => script.failure = self.string(v, &key)?.to_owned(),
                    "when" => {
                        let a = v.as_array().ok_or_else(|| {
                            self.err(&key, format!("must be an array of tables: write [[{key}]]"))
                        })?;
                        for (j, c) in a.iter().enumerate() {
                            script.cases.push(self.case(c, def, &format!("{key}[{j}]"))?);
                        }
                    }
                    _ => {
                        return Err(self.err(
                            &key,
                            "unknown key (externs take takes, takes_per_unit, unit_arg, returns, fail_calls, failure and [[when]])",
                        ))
                    }
                }
            }
            if let Some(i) = unit_arg {
                match &mut script.per_unit {
                    Some((arg, _)) => *arg = i,
                    None => {
                        return Err(
                            self.err(&format!("{section}.unit_arg"), "goes with `takes_per_unit`")
                        )
                    }
                }
            }
            if let Some((i, _)) = script.per_unit {
                if !matches!(def.params.get(i), Some(Type::Int | Type::Float)) {
                    return Err(self.err(
                        &format!("{section}.takes_per_unit"),
                        format!("argument {i} of `{name}` is not a number: give `unit_arg`"),
                    ));
                }
            }
            sc.externs.insert(ExternId(x as u32), script);
        }
        Ok(())
    }

    /// One `[[externs.NAME.when]]` table.
    fn case(
        &self,
        v: &toml::Value,
        def: &rpl_bytecode::module::ExternDef,
        key: &str,
    ) -> Result<ExternCase, ScenarioError> {
        let t = v
            .as_table()
            .ok_or_else(|| self.err(key, "must be a table"))?;
        let mut case = ExternCase::default();
        let Some(args) = t.get("args") else {
            return Err(self.err(key, "needs `args`, the arguments it answers"));
        };
        let args = args
            .as_array()
            .ok_or_else(|| self.err(&format!("{key}.args"), "must be an array"))?;
        if args.len() != def.params.len() {
            return Err(self.err(
                &format!("{key}.args"),
                format!(
                    "`{}` takes {} argument(s), {} given",
                    def.name,
                    def.params.len(),
                    args.len()
                ),
            ));
        }
        for (j, (a, ty)) in args.iter().zip(&def.params).enumerate() {
            case.args
                .push(self.value(a, *ty, &format!("{key}.args[{j}]"))?);
        }
        for (k, v) in t {
            let full = format!("{key}.{k}");
            match k.as_str() {
                "args" => {}
                "takes" if def.is_async => case.takes_us = Some(self.duration(v, &full)?),
                "takes" => {
                    return Err(self.err(
                        &full,
                        format!("`{}` is not async; only async externs take time", def.name),
                    ))
                }
                "returns" if def.ret == Type::Unit => {
                    return Err(self.err(&full, format!("`{}` returns nothing", def.name)));
                }
                "returns" => case.returns = Some(self.value(v, def.ret, &full)?),
                "fails" => case.fails = Some(self.string(v, &full)?.to_owned()),
                _ => {
                    return Err(self.err(
                        &full,
                        "unknown key ([[when]] takes args, and takes, returns or fails)",
                    ))
                }
            }
        }
        Ok(case)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_count_days_from_the_unix_epoch() {
        assert_eq!(parse_date("1970-01-01"), Some(0));
        assert_eq!(parse_date(DEFAULT_DATE), Some(DEFAULT_DATE_DAYS));
        assert_eq!(parse_date("2026-12-24"), Some(20_811));
        assert_eq!(parse_date("2024-02-29"), Some(19_782));
        for bad in [
            "2023-02-29",
            "1969-12-31",
            "2026-13-01",
            "2026-1-01",
            "26-12-24",
            "2026-12-24x",
        ] {
            assert_eq!(parse_date(bad), None, "{bad}");
        }
    }

    #[test]
    fn durations() {
        assert_eq!(parse_duration("500ms"), Some(500_000));
        assert_eq!(parse_duration("90s"), Some(90_000_000));
        assert_eq!(parse_duration("1h10s"), Some(3_610_000_000));
        assert_eq!(parse_duration("1h2min"), Some(3_720_000_000));
        assert_eq!(parse_duration("1.5s"), Some(1_500_000));
        for bad in ["", "5", "5m", "1.2.3s", "s", "1h 2min", "-1s"] {
            assert_eq!(parse_duration(bad), None, "{bad}");
        }
    }

    #[test]
    fn times_of_day() {
        assert_eq!(parse_time_of_day("08:59"), Some((8 * 60 + 59) * 60_000_000));
        assert_eq!(parse_time_of_day("23:59:59"), Some(86_399_000_000));
        for bad in ["24:00", "8:59", "12:60", "12", "aa:bb"] {
            assert_eq!(parse_time_of_day(bad), None, "{bad}");
        }
    }
}

#[cfg(test)]
mod limit_tests {
    use super::RunLimits;
    use rpl_vm::Config;

    /// Each `[limits]` key, set and applied, changes the configuration
    /// exactly as the VM's own table does for that name.
    #[test]
    fn each_limit_key_applies_as_the_vms_table_says() {
        for key in RunLimits::KEYS {
            let mut limits = RunLimits::default();
            assert!(limits.set(key, 4242), "{key}");
            let mut applied = Config::default();
            limits.apply(&mut applied);
            let mut want = Config::default();
            assert!(want.set_limit(key, 4242));
            assert_eq!(applied, want, "{key}");
            assert_ne!(applied, Config::default(), "{key} changed nothing");
        }
        assert!(!RunLimits::default().set("stack", 1));
    }
}
