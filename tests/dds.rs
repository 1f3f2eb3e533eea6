//! The `dds` tests (`features/dds.rs`), which need the `dds` feature.
//! `cargo test --workspace` turns it on (the bridge's dev-dependency on
//! `rpl` asks for `live` and `dds`); built without it, this target fails
//! saying how to run it, rather than passing with no tests.

#[cfg(feature = "dds")]
#[path = "features/dds.rs"]
mod tests;

#[cfg(not(feature = "dds"))]
#[test]
fn built_without_the_dds_feature() {
    panic!(
        "tests/features/dds.rs needs the `dds` feature: run `cargo test -p rpl-cli --features live,dds --test dds` (or `cargo test --workspace --all-features`)"
    );
}
