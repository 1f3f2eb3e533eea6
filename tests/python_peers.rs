//! The `python_peers` tests (`features/python_peers.rs`), which need the `live` feature.
//! `cargo test --workspace` turns it on (the bridge's dev-dependency on
//! `rpl` asks for `live` and `dds`); built without it, this target fails
//! saying how to run it, rather than passing with no tests.

#[cfg(feature = "live")]
#[path = "features/python_peers.rs"]
mod tests;

#[cfg(not(feature = "live"))]
#[test]
fn built_without_the_live_feature() {
    panic!(
        "tests/features/python_peers.rs needs the `live` feature: run `cargo test -p rpl-cli --features live --test python_peers` (or `cargo test --workspace --all-features`)"
    );
}
