//! Event timers: `every d`, `every d from HH:MM` and `at HH:MM`, each due
//! on the first tick at or after its time.
//!
//! A timer keeps the virtual time of its next occurrence, not the tick, so
//! it never drifts; when several occurrences fall in one tick (an `every`
//! shorter than the period) they are dispatched as one, counted.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::EventId;
use alloc::collections::BTreeMap;
use rpl_bytecode::module::EventSource;
use rpl_bytecode::{Module, Type, Value};

/// Microseconds in a day.
pub const DAY_US: i64 = 86_400_000_000;

#[derive(Clone)]
pub struct Timers {
    /// (due tick, event) to the virtual time it is due at.
    queue: BTreeMap<(u64, EventId), i64>,
    /// Each timer's step, by event (0 for events that are not timers).
    step: Vec<i64>,
    period_us: i64,
    /// The first key's tick (`u64::MAX` when there are no timers), so an
    /// idle tick costs one comparison.
    next_tick: u64,
}

fn too_short(event: &str, every_us: i64, period_us: i64) -> String {
    let d = |us: i64| Value::Int(us).display(Type::Duration).to_string();
    format!(
        "`@{event}` every {} is shorter than the tick period ({}): several occurrences fall in one tick, and are dispatched as one whose event record counts them",
        d(every_us),
        d(period_us)
    )
}

/// The first tick at or after virtual time `us`.
pub fn tick_at(us: i64, period_us: i64) -> u64 {
    (us.max(0) as u64).div_ceil(period_us as u64)
}

impl Timers {
    /// Schedules every timer of `m` for a run whose clock reads `start_us`
    /// at tick 0. Also returns a warning for each `every` shorter than the
    /// period.
    pub fn new(m: &Module, period_us: i64, start_us: i64) -> (Timers, Vec<String>) {
        let mut t = Timers {
            queue: BTreeMap::new(),
            step: vec![0; m.events.len()],
            period_us,
            next_tick: u64::MAX,
        };
        let mut warnings = Vec::new();
        let start = start_us.rem_euclid(DAY_US);
        for (ei, e) in m.events.iter().enumerate() {
            let (first, step) = match e.source {
                EventSource::Every { period_us: p } => {
                    if p < period_us {
                        warnings.push(too_short(&e.name, p, period_us));
                    }
                    (p, p)
                }
                EventSource::EveryFrom {
                    period_us: p,
                    from_us,
                } => {
                    if p < period_us {
                        warnings.push(too_short(&e.name, p, period_us));
                    }
                    ((from_us - start).rem_euclid(p), p)
                }
                EventSource::At { time_us } => ((time_us - start).rem_euclid(DAY_US), DAY_US),
                _ => continue,
            };
            t.step[ei] = step;
            t.queue
                .insert((tick_at(first, period_us), EventId(ei as u32)), first);
        }
        t.next_tick = t.first_tick();
        (t, warnings)
    }

    /// The next timer due at or before `tick` (whose time is `now_us`), with
    /// the number of its occurrences that fell due; it is rescheduled.
    #[inline]
    pub fn pop_due(&mut self, tick: u64, now_us: i64) -> Option<(EventId, u32)> {
        if tick < self.next_tick {
            return None;
        }
        self.pop_due_now(tick, now_us)
    }

    /// The tick the next timer is due (`u64::MAX` when none is).
    #[inline]
    pub fn next_tick(&self) -> u64 {
        self.next_tick
    }

    fn first_tick(&self) -> u64 {
        self.queue.first_key_value().map_or(u64::MAX, |(k, _)| k.0)
    }

    #[inline(never)]
    fn pop_due_now(&mut self, tick: u64, now_us: i64) -> Option<(EventId, u32)> {
        let (&(t, e), &due) = self.queue.first_key_value()?;
        if t > tick {
            return None;
        }
        self.queue.remove(&(t, e));
        let step = self.step[e.ix()].max(1);
        let count = ((now_us - due).max(0) / step).saturating_add(1);
        let next = due.saturating_add(count.saturating_mul(step));
        let nt = tick_at(next, self.period_us).max(tick + 1);
        self.queue.insert((nt, e), next);
        self.next_tick = self.first_tick();
        Some((e, u32::try_from(count).unwrap_or(u32::MAX)))
    }
}
