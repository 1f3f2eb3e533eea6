//! Conformance tests: every `spec/conformance/NAME.expect` names a program
//! and a scenario (by default `NAME.rpl` and `NAME.toml` beside it), and
//! lists trace records that the run must produce. Line forms:
//!
//! - `{…}`: a record that must appear, after the previous such line's
//!   match (in order). It must give `tick` or `t_ms`: a line without a
//!   time cannot tell a right run from one that is hours off.
//! - `!{…}`: a record that must not appear anywhere in the run.
//! - `=N {…}`: exactly `N` records of the run match.
//! - `#` comments, and the headers `# program: PATH` and `# scenario: PATH`
//!   (relative to the repository).
//!
//! A record matches when every field the line gives equals the actual
//! record's (other fields may differ). Every line is checked against the
//! trace schema of `spec/semantics.md` §2.10 first (known `kind`, known
//! fields for that kind, known values for enumerated fields), so that a
//! misspelt line cannot pass by never matching. Every record the runs
//! produce is checked against the same table, so the table stays complete.

use rpl::runner::Runner;
use rpl::scenario::Scenario;
use serde_json::{Map, Value as Json};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The trace schema as `spec/semantics.md` §2.10 documents it.
struct Schema {
    /// Fields of each kind (with `tick`, `t_ms` and `kind`).
    fields: BTreeMap<String, BTreeSet<String>>,
    /// Allowed values of enumerated string fields.
    values: BTreeMap<String, BTreeSet<String>>,
}

/// Removes parenthesised text, nested or not.
fn strip_parens(s: &str) -> String {
    let mut depth = 0usize;
    s.chars()
        .filter(|&c| {
            match c {
                '(' => depth += 1,
                ')' => {
                    depth = depth.saturating_sub(1);
                    return false;
                }
                _ => {}
            }
            depth == 0
        })
        .collect()
}

/// The texts between backticks.
fn ticked(s: &str) -> Vec<&str> {
    s.split('`').skip(1).step_by(2).collect()
}

/// The leading identifier of a ticked field (`hook: true` is `hook`).
fn ident(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

fn schema() -> Schema {
    let text = std::fs::read_to_string(root().join("spec/semantics.md")).expect("semantics.md");
    let section = text
        .split("### 2.10 The trace")
        .nth(1)
        .expect("semantics.md has §2.10");
    let mut fields = BTreeMap::new();
    let mut values: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for row in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (kind, desc) = (ticked(cells[1])[0], cells[2]);
        let mut set: BTreeSet<String> = ["tick", "t_ms", "kind"].map(String::from).into();
        for f in ticked(&strip_parens(desc)) {
            if !ident(f).is_empty() {
                set.insert(ident(f).to_owned());
            }
        }
        // `field` (`a`, `b`, …): the values of an enumerated field.
        for (i, part) in desc.split('`').enumerate().skip(1).step_by(2) {
            let rest = desc.split('`').skip(i + 1).collect::<Vec<_>>().join("`");
            let rest = rest.trim_start();
            if rest.starts_with('(') && part != "reason" {
                let inner: String = rest[1..].chars().take_while(|&c| c != ')').collect();
                let vals: BTreeSet<String> = ticked(&inner)
                    .into_iter()
                    .filter(|v| !v.is_empty() && ident(v) == *v)
                    .map(String::from)
                    .collect();
                if !vals.is_empty() {
                    values.entry(part.to_owned()).or_default().extend(vals);
                }
            }
        }
        fields.insert(kind.to_owned(), set);
    }
    let states = section
        .split("States are")
        .nth(1)
        .and_then(|s| s.split('.').next())
        .expect("§2.10 lists the states");
    let states: BTreeSet<String> = ticked(states).iter().map(|s| s.to_string()).collect();
    values.insert("from".into(), states.clone());
    values.insert("to".into(), states);
    values.insert("kind".into(), fields.keys().cloned().collect());
    assert!(fields.len() >= 7, "§2.10's table went missing: {fields:?}");
    Schema { fields, values }
}

impl Schema {
    /// Why `o` is not a record the schema allows, if it is not.
    fn check(&self, o: &Map<String, Json>) -> Result<(), String> {
        let kind = o
            .get("kind")
            .and_then(Json::as_str)
            .ok_or("gives no `kind`")?;
        let fields = self
            .fields
            .get(kind)
            .ok_or_else(|| format!("unknown kind `{kind}`"))?;
        for (k, v) in o {
            if !fields.contains(k) {
                return Err(format!("a `{kind}` record has no field `{k}`"));
            }
            if let (Some(allowed), Some(s)) = (self.values.get(k), v.as_str()) {
                if !allowed.contains(s) {
                    return Err(format!("`{k}` is never `{s}`"));
                }
            }
        }
        Ok(())
    }
}

/// The run's trace as JSON objects.
fn trace(program: &Path, scenario: &Path) -> Vec<Map<String, Json>> {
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
            match serde_json::from_str(&r.to_json(&m)) {
                Ok(Json::Object(o)) => out.push(o),
                other => panic!("a record is not a JSON object: {other:?}"),
            }
        }
    }
    assert!(runner.errors.is_empty(), "{:?}", runner.errors);
    out
}

fn matches(want: &Map<String, Json>, got: &Map<String, Json>) -> bool {
    want.iter().all(|(k, v)| got.get(k) == Some(v))
}

/// One line of an `.expect` file.
enum Line {
    Wanted(Map<String, Json>),
    Banned(Map<String, Json>),
    Count(usize, Map<String, Json>),
}

/// An `.expect` file, parsed and checked against the schema.
struct Expect {
    program: PathBuf,
    scenario: PathBuf,
    lines: Vec<(usize, Line)>,
}

fn parse(expect: &Path, schema: &Schema) -> Result<Expect, String> {
    let text = std::fs::read_to_string(expect).map_err(|e| e.to_string())?;
    let stem = expect.with_extension("");
    let mut out = Expect {
        program: stem.with_extension("rpl"),
        scenario: stem.with_extension("toml"),
        lines: Vec::new(),
    };
    let object = |n: usize, s: &str| -> Result<Map<String, Json>, String> {
        let at = format!("{}:{n}", expect.display());
        match serde_json::from_str::<Json>(s.trim()) {
            Ok(Json::Object(o)) => {
                schema.check(&o).map_err(|e| format!("{at}: {e}"))?;
                Ok(o)
            }
            Ok(other) => Err(format!("{at}: not a JSON object: {other}")),
            Err(e) => Err(format!("{at}: {e}")),
        }
    };
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let line = line.trim();
        if let Some(p) = line.strip_prefix("# program:") {
            out.program = root().join(p.trim());
        } else if let Some(p) = line.strip_prefix("# scenario:") {
            out.scenario = root().join(p.trim());
        } else if line.is_empty() || line.starts_with('#') {
            continue;
        } else if let Some(b) = line.strip_prefix('!') {
            out.lines.push((n, Line::Banned(object(n, b)?)));
        } else if let Some(c) = line.strip_prefix('=') {
            let (count, rest) = c
                .split_once(' ')
                .ok_or_else(|| format!("{}:{n}: `=N {{…}}`", expect.display()))?;
            let count = count
                .parse()
                .map_err(|e| format!("{}:{n}: count `{count}`: {e}", expect.display()))?;
            out.lines.push((n, Line::Count(count, object(n, rest)?)));
        } else if line.starts_with('{') {
            let o = object(n, line)?;
            if !o.contains_key("tick") && !o.contains_key("t_ms") {
                return Err(format!(
                    "{}:{n}: a wanted record must give `tick` or `t_ms`",
                    expect.display()
                ));
            }
            out.lines.push((n, Line::Wanted(o)));
        } else {
            return Err(format!(
                "{}:{n}: not a record, `!`, `=N` or `#` line: {line}",
                expect.display()
            ));
        }
    }
    if !out.lines.iter().any(|(_, l)| matches!(l, Line::Wanted(_))) {
        return Err(format!(
            "{}: no wanted record: the file would pass on any run",
            expect.display()
        ));
    }
    Ok(out)
}

/// Runs one `.expect` file; returns how many lines it checked.
fn check(expect: &Path, schema: &Schema) -> Result<usize, String> {
    let e = parse(expect, schema)?;
    let records = trace(&e.program, &e.scenario);
    for r in &records {
        schema
            .check(r)
            .map_err(|why| format!("the VM wrote a record §2.10 does not list ({why}): {r:?}"))?;
    }
    let mut at = 0usize;
    for (line, l) in &e.lines {
        match l {
            Line::Wanted(w) => match records[at..].iter().position(|r| matches(w, r)) {
                Some(p) => at += p + 1,
                None => {
                    let near: Vec<String> = records
                        [at.saturating_sub(3)..(at + 12).min(records.len())]
                        .iter()
                        .map(|r| Json::Object(r.clone()).to_string())
                        .collect();
                    return Err(format!(
                        "{}:{line}: no record matches {} after the previous match.\nRecords from there:\n  {}",
                        expect.display(),
                        Json::Object(w.clone()),
                        near.join("\n  ")
                    ));
                }
            },
            Line::Banned(b) => {
                if let Some(r) = records.iter().find(|r| matches(b, r)) {
                    return Err(format!(
                        "{}:{line}: {} must not appear",
                        expect.display(),
                        Json::Object(r.clone())
                    ));
                }
            }
            Line::Count(n, c) => {
                let got = records.iter().filter(|r| matches(c, r)).count();
                if got != *n {
                    return Err(format!(
                        "{}:{line}: {got} records match {}, not {n}",
                        expect.display(),
                        Json::Object(c.clone())
                    ));
                }
            }
        }
    }
    Ok(e.lines.len())
}

fn expect_files() -> Vec<PathBuf> {
    let dir = root().join("spec/conformance");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("spec/conformance")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "expect"))
        .collect();
    files.sort();
    files
}

#[test]
fn conformance() {
    let schema = schema();
    let files = expect_files();
    let mut failures = Vec::new();
    let mut lines = 0;
    for f in &files {
        match check(f, &schema) {
            Ok(n) => lines += n,
            Err(e) => failures.push(e),
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
    assert!(
        lines >= files.len(),
        "{lines} lines in {} files",
        files.len()
    );
}

/// Every program in `spec/conformance/` is run by an `.expect` file, and
/// the conformance files `spec/semantics.md` names are exactly those
/// there are, so a test can neither go missing nor sit unnamed.
#[test]
fn every_program_and_every_named_test_exists() {
    let schema = schema();
    let files = expect_files();
    let dir = root().join("spec/conformance");
    let mut run: BTreeSet<PathBuf> = BTreeSet::new();
    for f in &files {
        let e = parse(f, &schema).unwrap_or_else(|e| panic!("{e}"));
        run.insert(e.program);
    }
    for entry in std::fs::read_dir(&dir).expect("spec/conformance") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|x| x == "rpl") {
            assert!(run.contains(&p), "{} has no .expect file", p.display());
        }
    }
    let spec = std::fs::read_to_string(root().join("spec/semantics.md")).expect("semantics.md");
    let named: BTreeSet<String> = ticked(&spec)
        .into_iter()
        .filter(|t| t.ends_with(".expect") && !t.contains('/'))
        .map(String::from)
        .collect();
    let present: BTreeSet<String> = files
        .iter()
        .map(|f| f.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        named, present,
        "spec/semantics.md must name every conformance file, and only those"
    );
}

/// The harness itself: lines that could never match are refused.
#[test]
fn malformed_lines_are_refused() {
    let schema = schema();
    let dir = std::env::temp_dir().join(format!("rpl-conf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cases = [
        ("", "no wanted record"),
        ("# only a comment\n", "no wanted record"),
        ("!{\"kind\":\"event\"}\n", "no wanted record"),
        (
            "{\"kind\":\"event\",\"event\":\"Go\"}\n",
            "must give `tick`",
        ),
        ("{\"tick\":0,\"kind\":\"evnt\"}\n", "unknown kind `evnt`"),
        ("{\"tick\":0}\n", "no `kind`"),
        (
            "{\"tick\":0,\"kind\":\"event\",\"evnet\":\"Go\"}\n",
            "no field `evnet`",
        ),
        (
            "!{\"tick\":0,\"kind\":\"state\",\"to\":\"runing\"}\n",
            "never `runing`",
        ),
        ("![\"kind\"]\n", "not a JSON object"),
        ("!{\"kind\":\"event\"\n", "EOF"),
        ("=x {\"tick\":0,\"kind\":\"event\"}\n", "count `x`"),
        ("tick 0 event Go\n", "not a record"),
    ];
    for (i, (text, why)) in cases.iter().enumerate() {
        let f = dir.join(format!("case{i}.expect"));
        std::fs::write(&f, text).expect("write");
        match parse(&f, &schema) {
            Ok(_) => panic!("{text:?} was accepted"),
            Err(e) => assert!(e.contains(why), "{text:?}: {e}"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
