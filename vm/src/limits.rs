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
