//! ARCHITECTURE.md's crate layers are true: every dependency of a
//! workspace crate on another is on a lower layer (`cargo metadata`).

use std::collections::BTreeMap;

/// The layers as ARCHITECTURE.md draws them: `layer N  crate (…)  crate …`.
fn layers() -> BTreeMap<String, u32> {
    let text = include_str!("../../ARCHITECTURE.md");
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("layer ") else {
            continue;
        };
        let (n, crates) = rest.split_once(' ').expect("layer N  crates");
        let n: u32 = n.parse().expect("a layer number");
        // The crate names are the words that start with `rpl`.
        for word in crates.split_whitespace() {
            if word.starts_with("rpl") {
                out.insert(word.to_owned(), n);
            }
        }
    }
    out
}

#[test]
fn the_crates_depend_only_downwards() {
    let layers = layers();
    assert!(layers.len() >= 10, "the layers were not found: {layers:?}");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let members: Vec<&serde_json::Value> = meta["packages"].as_array().unwrap().iter().collect();
    let ours: Vec<&str> = members
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    let mut checked = 0;
    for p in &members {
        let name = p["name"].as_str().unwrap();
        for d in p["dependencies"].as_array().unwrap() {
            let dep = d["name"].as_str().unwrap();
            // Dev-dependencies (tests, benches) may reach anywhere.
            if !ours.contains(&dep) || d["kind"].as_str() == Some("dev") {
                continue;
            }
            let (Some(&from), Some(&to)) = (layers.get(name), layers.get(dep)) else {
                panic!(
                    "`{name}` depends on `{dep}`, and ARCHITECTURE.md's layers lack one of them"
                );
            };
            assert!(
                to < from,
                "`{name}` (layer {from}) depends on `{dep}` (layer {to}): not downwards"
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} dependencies checked");
}
