//! The Runtime's statistics, written by the tick thread and read by anyone
//! without a lock: plain atomic counters and a lateness histogram, so a
//! monitor polling in a tight loop never delays a tick.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Timing and accounting of a [`super::Runtime`]. Lateness is how long
/// after its deadline a tick started.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RuntimeStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that ended after the next tick's deadline.
    pub overruns: u64,
    /// Percentiles over every tick so far, within 1/32 (about 3 %) of the
    /// true value.
    pub lateness_p50: Duration,
    /// The 99th percentile, likewise.
    pub lateness_p99: Duration,
    /// The latest a tick started.
    pub lateness_max: Duration,
    /// The longest a tick took to run.
    pub worst_tick: Duration,
    /// Inputs `send` refused: the input queue was full, or the Runtime was
    /// stopping (each handed back to the sender).
    pub inputs_refused: u64,
    /// Trace records dropped because nobody read the outputs and the
    /// output queue was full (the actions they came with are kept).
    pub records_dropped: u64,
    /// Ticks whose output was merged into a later one for that reason.
    pub outputs_merged: u64,
}

/// Sub-buckets per power of two: the histogram's relative precision.
const SUB: u64 = 32;
/// Values below `SUB` µs have a bucket each; above, 32 per octave up to
/// 2^40 µs (12 days).
const BUCKETS: usize = (SUB + SUB * 35) as usize;

fn bucket(us: u64) -> usize {
    if us < SUB {
        return us as usize;
    }
    let octave = 63 - u64::from(us.leading_zeros()); // ≥ 5
    let sub = (us >> (octave - 5)) & (SUB - 1);
    (((octave - 4) * SUB + sub) as usize).min(BUCKETS - 1)
}

/// The smallest value of bucket `b`.
fn floor(b: usize) -> u64 {
    let b = b as u64;
    if b < SUB {
        return b;
    }
    let octave = b / SUB + 4;
    let sub = b % SUB;
    (SUB + sub) << (octave - 5)
}

pub(super) struct Shared {
    ticks: AtomicU64,
    overruns: AtomicU64,
    max_late_ns: AtomicU64,
    worst_ns: AtomicU64,
    pub(super) inputs_refused: AtomicU64,
    records_dropped: AtomicU64,
    outputs_merged: AtomicU64,
    late_us: Box<[AtomicU64]>,
}

impl Shared {
    pub(super) fn new() -> Shared {
        Shared {
            ticks: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            max_late_ns: AtomicU64::new(0),
            worst_ns: AtomicU64::new(0),
            inputs_refused: AtomicU64::new(0),
            records_dropped: AtomicU64::new(0),
            outputs_merged: AtomicU64::new(0),
            late_us: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    /// One tick: its lateness, how long it ran, and whether it overran.
    pub(super) fn tick(&self, late: Duration, took: Duration, overrun: bool) {
        let ns = |d: Duration| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.max_late_ns.fetch_max(ns(late), Relaxed);
        self.worst_ns.fetch_max(ns(took), Relaxed);
        self.overruns.fetch_add(u64::from(overrun), Relaxed);
        let us = u64::try_from(late.as_micros()).unwrap_or(u64::MAX);
        self.late_us[bucket(us)].fetch_add(1, Relaxed);
        self.ticks.fetch_add(1, Relaxed);
    }

    pub(super) fn dropped(&self, records: u64) {
        self.records_dropped.fetch_add(records, Relaxed);
        self.outputs_merged.fetch_add(1, Relaxed);
    }

    pub(super) fn snapshot(&self) -> RuntimeStats {
        let counts: Vec<u64> = self.late_us.iter().map(|c| c.load(Relaxed)).collect();
        let total: u64 = counts.iter().sum();
        let pct = |p: u64| {
            if total == 0 {
                return Duration::ZERO;
            }
            // The smallest bucket with at least p % of the ticks at or
            // below it.
            let want = (total * p).div_ceil(100).max(1);
            let mut seen = 0;
            for (b, &c) in counts.iter().enumerate() {
                seen += c;
                if seen >= want {
                    return Duration::from_micros(floor(b));
                }
            }
            Duration::ZERO
        };
        RuntimeStats {
            ticks: self.ticks.load(Relaxed),
            overruns: self.overruns.load(Relaxed),
            lateness_p50: pct(50),
            lateness_p99: pct(99),
            lateness_max: Duration::from_nanos(self.max_late_ns.load(Relaxed)),
            worst_tick: Duration::from_nanos(self.worst_ns.load(Relaxed)),
            inputs_refused: self.inputs_refused.load(Relaxed),
            records_dropped: self.records_dropped.load(Relaxed),
            outputs_merged: self.outputs_merged.load(Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_ordered_and_within_a_thirty_second() {
        let mut last = 0;
        for us in (0..5000u64).chain([1 << 20, (1 << 20) + 12345, 1 << 39, u64::MAX]) {
            let b = bucket(us);
            assert!(b >= last, "{us}");
            last = b;
            let lo = floor(b);
            assert!(lo <= us, "{us}: floor {lo}");
            if us < 1 << 40 {
                assert!(us - lo <= us / SUB, "{us}: floor {lo}");
            }
        }
    }

    #[test]
    fn percentiles_come_from_the_histogram() {
        let s = Shared::new();
        for us in 1..=100u64 {
            s.tick(Duration::from_micros(us), Duration::from_micros(5), us > 98);
        }
        let r = s.snapshot();
        assert_eq!(r.ticks, 100);
        assert_eq!(r.overruns, 2);
        assert_eq!(r.lateness_p50, Duration::from_micros(50));
        assert_eq!(
            r.lateness_p99,
            Duration::from_micros(98),
            "99 lies in [98, 100)"
        );
        assert_eq!(r.lateness_max, Duration::from_micros(100));
        assert_eq!(r.worst_tick, Duration::from_micros(5));
    }
}
