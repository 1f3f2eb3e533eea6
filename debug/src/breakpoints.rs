//! Breakpoints: source lines (with conditions), events, behaviours'
//! state changes, rule activations, functions, and ticks or times.

use crate::watch::{Mark, Seen};
use crate::DebugError;
use rpl_bytecode::Module;
use rpl_vm::probe::Runner;

/// A place the run stops when it passes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Breakpoint {
    /// A source line (of the joined source), where it starts in a frame;
    /// with a condition, only where it holds.
    Line {
        /// The line.
        joined: u32,
        /// An expression (`crate::eval`) that must be true.
        condition: Option<String>,
    },
    /// `@E`: where the event is made to occur: `fire` in its detector,
    /// `emit`, or the start of a tick whose inputs or timers bring it.
    Event(u32),
    /// `$B`: where the behaviour's state changes: a run of it starts, an
    /// instruction joins, suspends, resumes, quits or restarts it, or (at
    /// the start of the next tick) the scheduler changed it with no
    /// instruction naming it.
    Behaviour(u32),
    /// `#N`: where rule `N` is offered an occurrence (its top handler's
    /// guard runs; a guard that passes activates it).
    Rule(u32),
    /// A function, where it is entered.
    Function(u32),
    /// The start of a tick (`tick 6000`, or a time of day `08:59:10`).
    Tick(u64),
}

impl Breakpoint {
    /// A breakpoint by name: `@E`, `$B`, `#2`, `tick 6000`, a time of day
    /// `09:00` or `08:59:10.5` (the first tick at or after it), or a
    /// function's name.
    ///
    /// # Errors
    /// A name the program does not have.
    pub fn parse(
        m: &Module,
        config: &rpl_vm::Config,
        text: &str,
    ) -> Result<Breakpoint, DebugError> {
        let text = text.trim();
        let bad = |what: &str| {
            Err(DebugError::Bad(format!(
                "no {what} `{text}` in the program"
            )))
        };
        if let Some(e) = text.strip_prefix('@') {
            return match m.event(e) {
                Some(id) => Ok(Breakpoint::Event(id.0)),
                None => bad("event"),
            };
        }
        if let Some(b) = text.strip_prefix('$') {
            return match m.behaviours.iter().position(|d| d.name == b) {
                Some(i) => Ok(Breakpoint::Behaviour(i as u32)),
                None => bad("behaviour"),
            };
        }
        if let Some(r) = text.strip_prefix('#') {
            return match r.parse::<u32>() {
                Ok(n) if (n as usize) < m.rules.len() => Ok(Breakpoint::Rule(n)),
                _ => bad("rule"),
            };
        }
        if let Some(n) = text.strip_prefix("tick ") {
            return n
                .trim()
                .parse()
                .map(Breakpoint::Tick)
                .map_err(|_| DebugError::Bad(format!("`{text}`: a tick is a number")));
        }
        if text.starts_with(|c: char| c.is_ascii_digit()) {
            let us = time_of_day(text).ok_or_else(|| {
                DebugError::Bad(format!("`{text}` is not a time of day (HH:MM[:SS[.fff]])"))
            })?;
            let since = us - config.start_us.rem_euclid(86_400_000_000);
            let since = if since < 0 {
                since + 86_400_000_000
            } else {
                since
            };
            let period = config.period_us.max(1);
            return Ok(Breakpoint::Tick((since as u64).div_ceil(period as u64)));
        }
        match m.funcs.iter().position(|f| f.name == text) {
            Some(f) => Ok(Breakpoint::Function(f as u32)),
            None => bad("function, event (@E), behaviour ($B), rule (#N), tick or time"),
        }
    }
}

/// `HH:MM[:SS[.fff]]` in microseconds since midnight.
fn time_of_day(t: &str) -> Option<i64> {
    let mut parts = t.split(':');
    let h: i64 = parts.next()?.parse().ok()?;
    let mi: i64 = parts.next()?.parse().ok()?;
    let s: f64 = match parts.next() {
        Some(s) => s.parse().ok()?,
        None => 0.0,
    };
    if parts.next().is_some()
        || !(0..24).contains(&h)
        || !(0..60).contains(&mi)
        || !(0.0..60.0).contains(&s)
    {
        return None;
    }
    Some((h * 3600 + mi * 60) * 1_000_000 + (s * 1e6).round() as i64)
}

/// The breakpoints set.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Breakpoints {
    /// Every one, in the order set.
    pub list: Vec<Breakpoint>,
}

impl Breakpoints {
    /// Whether `x` is a stop a breakpoint names: what it names, if so.
    pub fn hit(&self, x: &Seen, m: &Module) -> Option<String> {
        self.list.iter().find_map(|b| {
            let s = &x.stop;
            let yes = match b {
                Breakpoint::Line { joined, condition } => {
                    x.line_stop
                        && s.line == *joined
                        && (condition.is_none() || x.held == Some(true))
                }
                Breakpoint::Event(e) => x.mark == Some(Mark::Occurs(*e)),
                Breakpoint::Behaviour(bi) => {
                    matches!(x.mark, Some(Mark::Joins(j) | Mark::Names(j)) if j == *bi)
                        || (s.first
                            && matches!(s.who, Runner::Behaviour(slot)
                                if m.instance_of(slot).is_some_and(|(d, _)| d == *bi)))
                }
                Breakpoint::Rule(r) => {
                    s.first
                        && s.who == Runner::Bounded
                        && m.rules
                            .get(*r as usize)
                            .and_then(|d| d.handlers.first())
                            .is_some_and(|h| h.func == s.func)
                }
                Breakpoint::Function(f) => {
                    x.line_stop && s.func == *f && Some(s.pc) == entry(m, *f)
                }
                Breakpoint::Tick(_) => false,
            };
            yes.then(|| describe(b, m))
        })
    }

    /// Whether the start of tick `t` is a stop a breakpoint names: a tick
    /// breakpoint, or an event the tick's inputs or timers bring
    /// (`events`: the tick's event records).
    pub fn at_tick(&self, t: u64, events: &[String], m: &Module) -> Option<String> {
        self.list.iter().find_map(|b| match b {
            Breakpoint::Tick(n) if *n == t => Some(describe(b, m)),
            Breakpoint::Event(e) => {
                let name = &m.events.get(*e as usize)?.name;
                events
                    .iter()
                    .any(|r| {
                        let j: serde_json::Value = serde_json::from_str(r).unwrap_or_default();
                        j["event"].as_str() == Some(name.as_str())
                            && matches!(j["source"].as_str(), Some("host" | "timer" | "runtime"))
                    })
                    .then(|| describe(b, m))
            }
            _ => None,
        })
    }

    /// Whether tick `t`'s trace records (`records`, JSON lines) hold a
    /// state change of a behaviour a breakpoint names that no stop in the
    /// tick showed (no instruction named it and no run of it started: it
    /// was preempted, held by a resource, waited, finished, faulted): the
    /// start of the next tick is where it shows.
    pub fn after_tick(&self, records: &[String], m: &Module) -> Option<String> {
        // Reasons an instruction or a run's start is the stop of.
        const SHOWN: [&str; 7] = [
            "join",
            "suspend",
            "resume",
            "quit",
            "restart",
            "woke",
            "async call completed",
        ];
        self.list.iter().find_map(|b| {
            let Breakpoint::Behaviour(bi) = b else {
                return None;
            };
            let name = &m.behaviours.get(*bi as usize)?.name;
            records.iter().find_map(|r| {
                let j: serde_json::Value = serde_json::from_str(r).ok()?;
                let who = j["behaviour"].as_str()?;
                let base = who.split('#').next().unwrap_or(who);
                let reason = j["reason"].as_str().unwrap_or("");
                (j["kind"] == "state"
                    && base == name
                    && !SHOWN.iter().any(|s| reason.starts_with(s)))
                .then(|| format!("${who} {} ({reason})", j["to"].as_str().unwrap_or("?")))
            })
        })
    }

    /// The first tick after `t` a tick breakpoint names.
    pub fn next_tick_after(&self, t: u64) -> Option<u64> {
        self.list
            .iter()
            .filter_map(|b| match b {
                Breakpoint::Tick(n) if *n > t => Some(*n),
                _ => None,
            })
            .min()
    }

    /// The conditions to read, by joined line.
    pub fn conditions(&self) -> Vec<(u32, String)> {
        self.list
            .iter()
            .filter_map(|b| match b {
                Breakpoint::Line {
                    joined,
                    condition: Some(c),
                } => Some((*joined, c.clone())),
                _ => None,
            })
            .collect()
    }
}

/// The first instruction of function `f` that has a line of its own.
fn entry(m: &Module, f: u32) -> Option<u32> {
    m.funcs
        .get(f as usize)?
        .lines
        .iter()
        .find(|l| l.1 != 0)
        .map(|l| l.0)
}

/// A breakpoint as a stop's reason names it.
pub fn describe(b: &Breakpoint, m: &Module) -> String {
    match b {
        Breakpoint::Line { joined, condition } => {
            let (file, line) = crate::snapshot::file_line(m, *joined);
            match condition {
                Some(c) => format!("{file}:{line} when {c}"),
                None => format!("{file}:{line}"),
            }
        }
        Breakpoint::Event(e) => format!(
            "@{}",
            m.events.get(*e as usize).map_or("?", |d| d.name.as_str())
        ),
        Breakpoint::Behaviour(b) => format!(
            "${}",
            m.behaviours
                .get(*b as usize)
                .map_or("?", |d| d.name.as_str())
        ),
        Breakpoint::Rule(r) => format!("#{r}"),
        Breakpoint::Function(f) => m
            .funcs
            .get(*f as usize)
            .map_or("?".into(), |d| d.name.clone()),
        Breakpoint::Tick(t) => format!("tick {t}"),
    }
}
