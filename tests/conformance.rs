//! Conformance tests: every `spec/conformance/NAME.expect` names a program
//! and a scenario (by default `NAME.rpl` and `NAME.toml` beside it), and
//! lists trace records that the run must produce, in order. A record
//! matches when every field it gives equals the actual record's (other
//! fields may differ). A line starting with `!` is a record that must not
//! appear anywhere in the run. `#` lines are comments, except the headers
//! `# program: PATH` and `# scenario: PATH` (relative to the repository).

use rpl::runner::Runner;
use rpl::scenario::Scenario;
use serde_json::Value as Json;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The run's trace as JSON values.
fn trace(program: &Path, scenario: &Path) -> Vec<Json> {
    let src =
        std::fs::read_to_string(program).unwrap_or_else(|e| panic!("{}: {e}", program.display()));
    let module = rpl::compile(&src, &program.display().to_string())
        .unwrap_or_else(|d| panic!("{}: {d:?}", program.display()))
        .module;
    let text =
        std::fs::read_to_string(scenario).unwrap_or_else(|e| panic!("{}: {e}", scenario.display()));
    let sc = Scenario::parse(&text, &scenario.display().to_string(), &module)
        .unwrap_or_else(|e| panic!("{e}"));
    let verified = rpl::verify(module).expect("verifies");
    let m = verified.module().clone();
    let mut runner = Runner::new(verified, sc, rpl::Config::default()).expect("links");
    let mut out = Vec::new();
    for _ in 0..runner.ticks() {
        let report = runner.step();
        for r in report.records {
            out.push(serde_json::from_str(&r.to_json(&m)).expect("records are JSON"));
        }
    }
    assert!(runner.errors.is_empty(), "{:?}", runner.errors);
    out
}

fn matches(want: &Json, got: &Json) -> bool {
    want.as_object()
        .is_some_and(|w| w.iter().all(|(k, v)| got.get(k) == Some(v)))
}

fn check(expect: &Path) -> Result<usize, String> {
    let text = std::fs::read_to_string(expect).map_err(|e| e.to_string())?;
    let stem = expect.with_extension("");
    let mut program = stem.with_extension("rpl");
    let mut scenario = stem.with_extension("toml");
    let mut wanted = Vec::new();
    let mut banned = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(p) = line.strip_prefix("# program:") {
            program = root().join(p.trim());
        } else if let Some(p) = line.strip_prefix("# scenario:") {
            scenario = root().join(p.trim());
        } else if line.is_empty() || line.starts_with('#') {
            continue;
        } else if let Some(b) = line.strip_prefix('!') {
            banned.push((
                i + 1,
                serde_json::from_str::<Json>(b).map_err(|e| format!("line {}: {e}", i + 1))?,
            ));
        } else {
            wanted.push((
                i + 1,
                serde_json::from_str::<Json>(line).map_err(|e| format!("line {}: {e}", i + 1))?,
            ));
        }
    }
    let records = trace(&program, &scenario);
    let mut at = 0usize;
    for (line, w) in &wanted {
        match records[at..].iter().position(|r| matches(w, r)) {
            Some(p) => at += p + 1,
            None => {
                let near: Vec<String> = records[at.saturating_sub(3)..(at + 12).min(records.len())]
                    .iter()
                    .map(|r| r.to_string())
                    .collect();
                return Err(format!(
                    "{}:{line}: no record matches {w} after the previous match.\nRecords from there:\n  {}",
                    expect.display(),
                    near.join("\n  ")
                ));
            }
        }
    }
    for (line, b) in &banned {
        if let Some(r) = records.iter().find(|r| matches(b, r)) {
            return Err(format!("{}:{line}: {r} must not appear", expect.display()));
        }
    }
    Ok(wanted.len() + banned.len())
}

#[test]
fn conformance() {
    let dir = root().join("spec/conformance");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("spec/conformance")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "expect"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "conformance tests went missing");
    let failures: Vec<String> = files.iter().filter_map(|f| check(f).err()).collect();
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}
