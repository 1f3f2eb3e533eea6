//! The `fleet` tests (`features/fleet.rs`), which need the `live` feature.
//! `cargo test --workspace` turns it on (the bridge's dev-dependency on
//! `rpl` asks for `live` and `dds`); built without it, this target fails
//! saying how to run it, rather than passing with no tests.

#[cfg(feature = "live")]
#[path = "features/fleet.rs"]
mod tests;

#[cfg(not(feature = "live"))]
#[test]
fn built_without_the_live_feature() {
    panic!(
        "tests/features/fleet.rs needs the `live` feature: run `cargo test -p rpl-cli --features live --test fleet` (or `cargo test --workspace --all-features`)"
    );
}
