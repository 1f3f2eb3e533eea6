//! The tests that need `rpl-cli`'s `live` feature (the bridge, the fleet,
//! the Python peers) and its `dds` feature (Cyclone DDS), one binary. The
//! README's `cargo test --workspace --all-features` turns both on; built
//! without them, this target fails saying how to run it, rather than
//! passing with no tests.

use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

/// The DDS tests used to be a binary of their own and ran alone; their
/// discovery and `wait_ms` timings are in wall-clock time. Each of them
/// takes this lock to write, every other test here to read, so that they
/// still run alone.
static TURN: RwLock<()> = RwLock::new(());

#[allow(dead_code)]
fn turn_read() -> RwLockReadGuard<'static, ()> {
    TURN.read().unwrap_or_else(|e| e.into_inner())
}

#[allow(dead_code)]
fn turn_write() -> RwLockWriteGuard<'static, ()> {
    TURN.write().unwrap_or_else(|e| e.into_inner())
}

#[path = "../common/mod.rs"]
mod common;
#[cfg(feature = "dds")]
mod dds;
#[cfg(feature = "live")]
mod fib;
#[cfg(feature = "live")]
mod fleet;
#[cfg(feature = "live")]
mod live;
#[cfg(feature = "live")]
#[path = "../support/loopback.rs"]
mod loopback;
#[cfg(feature = "live")]
#[path = "../support/poll.rs"]
mod poll;
#[cfg(feature = "live")]
mod process;
#[cfg(feature = "live")]
mod python_peers;

#[cfg(not(all(feature = "live", feature = "dds")))]
#[test]
fn built_without_the_live_and_dds_features() {
    panic!(
        "tests/features/ needs the `live` and `dds` features: run `cargo test -p rpl-cli --features live,dds --test features` (or `cargo test --workspace --all-features`)"
    );
}
