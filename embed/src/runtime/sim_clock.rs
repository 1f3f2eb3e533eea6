//! A clock from outside that drives the ticks instead of the wall clock:
//! simulation time, as Gazebo or Isaac publish it on ROS 2's `/clock`.
//! Tick `k` runs once the clock has reached `origin + k × period`, where
//! the origin is the clock's first reading; a clock that jumps ahead runs
//! every tick in between, back to back, and a stopped clock stops the
//! ticks. The VM's time is its tick count either way, so a run driven by
//! this clock replays offline exactly like any other.

use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// The shared clock: advanced by the host (a `/clock` subscriber), read by
/// the tick thread.
#[derive(Debug, Default)]
pub struct SimClock {
    state: Mutex<State>,
    moved: Condvar,
}

#[derive(Debug, Default)]
struct State {
    /// The first reading, µs.
    origin: Option<i64>,
    /// The latest reading, µs.
    now: i64,
    /// When it last moved (for the ticks' lateness).
    moved_at: Option<Instant>,
    /// Readings earlier than the latest, ignored (a simulator reset).
    backwards: u64,
}

impl SimClock {
    /// A clock that has not been read yet: no tick runs until it is.
    pub fn new() -> SimClock {
        SimClock::default()
    }

    /// The clock reads `t_us` (µs, any epoch). A reading earlier than the
    /// latest is ignored and counted: ticks never run backwards. Returns
    /// whether it was taken.
    pub fn advance(&self, t_us: i64) -> bool {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if s.origin.is_some() && t_us < s.now {
            s.backwards += 1;
            return false;
        }
        s.origin.get_or_insert(t_us);
        s.now = t_us;
        s.moved_at = Some(Instant::now());
        self.moved.notify_all();
        true
    }

    /// The first reading, once there is one.
    pub fn origin(&self) -> Option<i64> {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).origin
    }

    /// The latest reading, once there is one.
    pub fn now(&self) -> Option<i64> {
        let s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.origin.map(|_| s.now)
    }

    /// How many readings went backwards and were ignored.
    pub fn backwards(&self) -> u64 {
        self.state
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .backwards
    }

    /// Waits until the clock is `offset_us` past its origin, or `timeout`
    /// passes. Returns when it moved past it, if it did.
    pub(crate) fn wait_past(&self, offset_us: i64, timeout: Duration) -> Option<Instant> {
        let due = |s: &State| {
            s.origin
                .is_some_and(|o| s.now.saturating_sub(o) >= offset_us)
        };
        let s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let (s, _) = self
            .moved
            .wait_timeout_while(s, timeout, |s| !due(s))
            .unwrap_or_else(|e| e.into_inner());
        due(&s).then(|| s.moved_at.unwrap_or_else(Instant::now))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_due_from_the_first_reading_and_never_go_back() {
        let c = SimClock::new();
        assert_eq!(c.wait_past(0, Duration::from_millis(1)), None, "unread");
        assert!(c.advance(5_000_000));
        assert!(c.wait_past(0, Duration::ZERO).is_some());
        assert!(c.wait_past(1, Duration::from_millis(1)).is_none());
        assert!(c.advance(5_010_000));
        assert!(c.wait_past(10_000, Duration::ZERO).is_some());
        assert!(!c.advance(5_000_000), "a reset is ignored");
        assert_eq!(
            (c.now(), c.origin(), c.backwards()),
            (Some(5_010_000), Some(5_000_000), 1)
        );
    }

    #[test]
    fn a_waiting_tick_wakes_when_the_clock_moves() {
        let c = std::sync::Arc::new(SimClock::new());
        c.advance(0);
        let c2 = c.clone();
        let t = std::thread::spawn(move || c2.wait_past(20_000, Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(20));
        c.advance(20_000);
        assert!(t.join().unwrap().is_some());
    }
}
