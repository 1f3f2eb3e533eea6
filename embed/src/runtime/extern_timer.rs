//! Timing of host externs, on the host's clock: nothing the program sees
//! depends on it.

use parking_lot::Mutex;
use rpl_bytecode::Value;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Measures how long host externs take, and counts the calls that take
/// longer than a budget as overruns. Wrap each extern's closure with
/// [`ExternTimer::wrap`] before giving it to the `Linker`. The timing is the
/// host's: nothing the program sees depends on it.
#[derive(Clone)]
pub struct ExternTimer {
    budget: Duration,
    stats: Arc<Mutex<std::collections::BTreeMap<String, ExternStats>>>,
}

/// What an [`ExternTimer`] measured for one extern.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ExternStats {
    /// Calls measured.
    pub calls: u64,
    /// Calls that took longer than the budget.
    pub overruns: u64,
    /// The longest call.
    pub worst: Duration,
}

impl ExternTimer {
    /// A timer that counts calls over `budget` as overruns.
    pub fn new(budget: Duration) -> ExternTimer {
        ExternTimer {
            budget,
            stats: Arc::new(Mutex::new(std::collections::BTreeMap::new())),
        }
    }

    /// `f`, timed under `name`.
    pub fn wrap<F>(
        &self,
        name: &str,
        mut f: F,
    ) -> impl FnMut(&[Value]) -> Result<Value, String> + Send + 'static
    where
        F: FnMut(&[Value]) -> Result<Value, String> + Send + 'static,
    {
        let stats = self.stats.clone();
        let budget = self.budget;
        let name = name.to_owned();
        move |args| {
            let t = Instant::now();
            let r = f(args);
            let took = t.elapsed();
            let mut s = stats.lock();
            let e = s.entry(name.clone()).or_default();
            e.calls += 1;
            e.overruns += (took > budget) as u64;
            e.worst = e.worst.max(took);
            r
        }
    }

    /// Measurements so far, by extern name.
    pub fn stats(&self) -> std::collections::BTreeMap<String, ExternStats> {
        self.stats.lock().clone()
    }
}
