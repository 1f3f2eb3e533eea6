//! Per-VM limits. Every one is enforced, and reaching one is a contained
//! fault of the thread that reached it, never a crash of the host.
#[allow(unused_imports)]
use crate::prelude::*;

/// What a VM may use.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Nested calls per thread, counted in frames (so the limit is the same
    /// on every platform).
    pub call_depth: u32,
    /// Bytes of strings a program may have alive at once.
    pub string_bytes: usize,
    /// Bytes the VM's meter may have charged at once: live strings, and
    /// every thread's registers at 16 bytes a slot (see
    /// `rpl_bytecode::REGISTER_BYTES`). A call or a string that would pass
    /// it faults.
    pub memory_bytes: usize,
    /// Events a tick may queue with `emit`, all threads together.
    pub queued_events: usize,
    /// Bytes a tick may log with `log(...)`, all threads together.
    pub log_bytes: usize,
    /// Green threads (behaviours, one instance each) a program may have;
    /// checked when the VM is built.
    pub threads: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            call_depth: 200,
            string_bytes: 1 << 20,
            memory_bytes: 64 << 20,
            queued_events: 4096,
            log_bytes: 1 << 16,
            threads: 4096,
        }
    }
}

/// The most fuel a tick may give (`Config::slice`, `budget`,
/// `bounded_budget`): 1,000 times the default budget, about a third of a
/// second of instructions. Past it a tick is not a tick, and a record or a
/// flag asking for more (10^18 made `rpl replay` run on forever) is
/// refused.
pub const MAX_FUEL: u64 = 100_000_000;

/// The largest each of [`Limits`]'s fields may be set to, in its order:
/// call depth, string bytes, memory bytes, queued events, log bytes,
/// threads.
pub const MAX_LIMITS: Limits = Limits {
    call_depth: 100_000,
    string_bytes: 1 << 30,
    memory_bytes: 4 << 30,
    queued_events: 1 << 20,
    log_bytes: 64 << 20,
    threads: 65_535,
};

impl Limits {
    /// Whether every limit is at least 1 and at most [`MAX_LIMITS`]'s;
    /// else which is not.
    ///
    /// # Errors
    /// The first limit out of range, by name.
    pub fn check(&self) -> Result<(), String> {
        let m = MAX_LIMITS;
        for (name, v, max) in [
            ("call_depth", self.call_depth as u64, m.call_depth as u64),
            (
                "string_bytes",
                self.string_bytes as u64,
                m.string_bytes as u64,
            ),
            (
                "memory_bytes",
                self.memory_bytes as u64,
                m.memory_bytes as u64,
            ),
            (
                "queued_events",
                self.queued_events as u64,
                m.queued_events as u64,
            ),
            ("log_bytes", self.log_bytes as u64, m.log_bytes as u64),
            ("threads", self.threads as u64, m.threads as u64),
        ] {
            if !(1..=max).contains(&v) {
                return Err(format!("`{name}` must be from 1 to {max}, not {v}"));
            }
        }
        Ok(())
    }
}
