//! Expectation files (`spec/expect.md`): what `rpl test` checks a
//! program's run against. An `NAME.expect` beside `NAME.rpl` lists trace
//! records the run on `NAME.toml` must produce (in order), must not
//! produce, or must produce exactly N times.
//!
//! Every line is checked against the trace schema of `spec/semantics.md`
//! §2.10 (compiled in: the spec's table is the one home of the schema), so
//! that a misspelt line cannot pass by never matching; and every record
//! the run writes is checked against the same table, so it stays complete.

use crate::runner::Runner;
use crate::scenario::Scenario;
use serde_json::{Map, Value as Json};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A trace record as JSON.
pub type Record = Map<String, Json>;

/// The trace schema: the kinds and their fields from `spec/semantics.md`
/// §2.10, and the values of the enumerated fields from the VM's own
/// enums, where it has them, so that what `rpl test` accepts is what the
/// VM writes (a `timed out` ticket was refused).
#[derive(Debug)]
pub struct Schema {
    /// Fields of each kind (with `tick`, `t_ms` and `kind`).
    pub fields: BTreeMap<String, BTreeSet<String>>,
    /// Allowed values of enumerated string fields, by (kind, field): one
    /// field name means different things in different kinds (`action`
    /// of a `rule`, a `ticket`, a `bridge` record).
    pub values: BTreeMap<(String, String), BTreeSet<String>>,
}

/// The enumerated fields whose values the VM names: (kind, field, names).
pub fn vm_values() -> Vec<(&'static str, &'static str, BTreeSet<String>)> {
    use rpl_vm::sched::trace::{RuleAction, TicketAction};
    vec![
        (
            "rule",
            "action",
            RuleAction::ALL
                .iter()
                .map(|a| a.name().to_owned())
                .collect(),
        ),
        (
            "ticket",
            "action",
            TicketAction::ALL
                .iter()
                .map(|a| a.name().to_owned())
                .collect(),
        ),
    ]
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
pub fn ticked(s: &str) -> Vec<&str> {
    s.split('`').skip(1).step_by(2).collect()
}

/// The leading identifier of a ticked field (`hook: true` is `hook`).
fn ident(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

impl Schema {
    /// The schema of `spec/semantics.md` as this build knows it.
    pub fn builtin() -> &'static Schema {
        static SCHEMA: OnceLock<Schema> = OnceLock::new();
        SCHEMA.get_or_init(|| {
            let mut s = Schema::parse(include_str!("../../spec/semantics.md"));
            for (kind, field, names) in vm_values() {
                s.values.insert((kind.into(), field.into()), names);
            }
            s
        })
    }

    /// The schema in the §2.10 table of `text` (empty if there is none).
    pub fn parse(text: &str) -> Schema {
        let section = text.split("### 2.10 The trace").nth(1).unwrap_or("");
        let mut fields = BTreeMap::new();
        let mut values: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
        for row in section.lines().filter(|l| l.starts_with("| `")) {
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let (Some(kind), Some(desc)) = (
                cells.get(1).and_then(|c| ticked(c).first().copied()),
                cells.get(2),
            ) else {
                continue;
            };
            let mut set: BTreeSet<String> = ["tick", "t_ms", "kind"].map(String::from).into();
            for f in ticked(&strip_parens(desc)) {
                if !ident(f).is_empty() {
                    set.insert(ident(f).to_owned());
                }
            }
            // `field` (`a`, `b`, …): the values of an enumerated field
            // (lower-case words: `timed out`, not `resource NAME`).
            for (i, part) in desc.split('`').enumerate().skip(1).step_by(2) {
                let rest = desc.split('`').skip(i + 1).collect::<Vec<_>>().join("`");
                let rest = rest.trim_start();
                if let Some(inner) = rest.strip_prefix('(').filter(|_| part != "reason") {
                    let inner: String = inner.chars().take_while(|&c| c != ')').collect();
                    let vals: BTreeSet<String> = ticked(&inner)
                        .into_iter()
                        .filter(|v| {
                            !v.is_empty()
                                && v.chars()
                                    .all(|c| c.is_ascii_lowercase() || c == '_' || c == ' ')
                        })
                        .map(String::from)
                        .collect();
                    if !vals.is_empty() {
                        values
                            .entry((kind.to_owned(), part.to_owned()))
                            .or_default()
                            .extend(vals);
                    }
                }
            }
            fields.insert(kind.to_owned(), set);
        }
        let states: BTreeSet<String> = section
            .split("States are")
            .nth(1)
            .and_then(|s| s.split('.').next())
            .map(|s| ticked(s).iter().map(|s| s.to_string()).collect())
            .unwrap_or_default();
        values.insert(("state".into(), "from".into()), states.clone());
        values.insert(("state".into(), "to".into()), states);
        Schema { fields, values }
    }

    /// Why `o` is not a record the schema allows, if it is not.
    pub fn check(&self, o: &Record) -> Result<(), String> {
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
            let allowed = self.values.get(&(kind.to_owned(), k.clone()));
            if let (Some(allowed), Some(s)) = (allowed, v.as_str()) {
                if !allowed.contains(s) {
                    return Err(format!("`{k}` is never `{s}`"));
                }
            }
        }
        Ok(())
    }
}

/// One checking line of an `.expect` file.
#[derive(Clone, Debug, PartialEq)]
pub enum Line {
    /// `{…}`: must appear, after the previous wanted line's match.
    Wanted(Record),
    /// `!{…}`: must not appear anywhere.
    Banned(Record),
    /// `=N {…}`: exactly N records match.
    Count(usize, Record),
}

/// A parsed `.expect` file.
#[derive(Clone, Debug)]
pub struct Expect {
    /// The file.
    pub path: PathBuf,
    /// The program it runs (`# program:`, else `NAME.rpl` beside it).
    pub program: PathBuf,
    /// Its scenario (`# scenario:`, else `NAME.toml` beside it if there
    /// is one, else the defaults).
    pub scenario: Option<PathBuf>,
    /// The checking lines, with their line numbers.
    pub lines: Vec<(usize, Line)>,
    /// The `# program:` and `# scenario:` headers as written, kept by
    /// `--bless`.
    pub headers: Vec<String>,
}

/// Whether every field `want` gives equals `got`'s.
pub fn matches(want: &Record, got: &Record) -> bool {
    want.iter().all(|(k, v)| got.get(k) == Some(v))
}

impl Expect {
    /// Parses `text`, the `.expect` file at `path`. Paths in headers are
    /// relative to the file's folder.
    ///
    /// # Errors
    /// The first bad line, as `path:line: why`.
    pub fn parse(path: &Path, text: &str, schema: &Schema) -> Result<Expect, String> {
        let dir = path.parent().unwrap_or(Path::new(""));
        let stem = path.with_extension("");
        let beside = stem.with_extension("toml");
        let mut out = Expect {
            path: path.to_path_buf(),
            program: stem.with_extension("rpl"),
            scenario: beside.is_file().then_some(beside),
            lines: Vec::new(),
            headers: Vec::new(),
        };
        let at = |n: usize| format!("{}:{n}", path.display());
        let object = |n: usize, s: &str| -> Result<Record, String> {
            match serde_json::from_str::<Json>(s.trim()) {
                Ok(Json::Object(o)) => {
                    schema.check(&o).map_err(|e| format!("{}: {e}", at(n)))?;
                    Ok(o)
                }
                Ok(other) => Err(format!("{}: not a JSON object: {other}", at(n))),
                Err(e) => Err(format!("{}: {e}", at(n))),
            }
        };
        for (i, raw) in text.lines().enumerate() {
            let n = i + 1;
            let line = raw.trim();
            if let Some(p) = line.strip_prefix("# program:") {
                out.program = dir.join(p.trim());
                out.headers.push(line.to_owned());
            } else if let Some(p) = line.strip_prefix("# scenario:") {
                out.scenario = Some(dir.join(p.trim()));
                out.headers.push(line.to_owned());
            } else if line.is_empty() || line.starts_with('#') {
                continue;
            } else if let Some(b) = line.strip_prefix('!') {
                out.lines.push((n, Line::Banned(object(n, b)?)));
            } else if let Some(c) = line.strip_prefix('=') {
                let (count, rest) = c
                    .split_once(' ')
                    .ok_or_else(|| format!("{}: write `=N {{…}}`", at(n)))?;
                let count = count
                    .parse()
                    .map_err(|e| format!("{}: count `{count}`: {e}", at(n)))?;
                out.lines.push((n, Line::Count(count, object(n, rest)?)));
            } else if line.starts_with('{') {
                let o = object(n, line)?;
                if !o.contains_key("tick") && !o.contains_key("t_ms") {
                    return Err(format!(
                        "{}: a wanted record must give `tick` or `t_ms`",
                        at(n)
                    ));
                }
                out.lines.push((n, Line::Wanted(o)));
            } else {
                return Err(format!(
                    "{}: not a record, `!`, `=N` or `#` line: {line}",
                    at(n)
                ));
            }
        }
        if !out.lines.iter().any(|(_, l)| matches!(l, Line::Wanted(_))) {
            return Err(format!(
                "{}: no wanted record: the file would pass on any run",
                path.display()
            ));
        }
        Ok(out)
    }

    /// Checks `records` (the run's trace) against the lines.
    ///
    /// # Errors
    /// The first line that does not hold, with the expected record and
    /// the actual ones around where it was looked for.
    pub fn check(&self, records: &[Record]) -> Result<(), String> {
        let show = |r: &Record| Json::Object(r.clone()).to_string();
        let mut at = 0usize;
        for (line, l) in &self.lines {
            let here = format!("{}:{line}", self.path.display());
            match l {
                Line::Wanted(w) => match records[at..].iter().position(|r| matches(w, r)) {
                    Some(p) => at += p + 1,
                    None => {
                        let near: Vec<String> = records
                            [at.saturating_sub(3)..(at + 12).min(records.len())]
                            .iter()
                            .map(show)
                            .collect();
                        return Err(format!(
                            "{here}: no record matches after the previous match\n  expected: {}\n  actual, from there:\n    {}",
                            show(w),
                            if near.is_empty() { "(the run ends)".to_owned() } else { near.join("\n    ") }
                        ));
                    }
                },
                Line::Banned(b) => {
                    if let Some(r) = records.iter().find(|r| matches(b, r)) {
                        return Err(format!(
                            "{here}: must not appear\n  banned: {}\n  actual: {}",
                            show(b),
                            show(r)
                        ));
                    }
                }
                Line::Count(n, c) => {
                    let got: Vec<&Record> = records.iter().filter(|r| matches(c, r)).collect();
                    if got.len() != *n {
                        let first: Vec<String> = got.iter().take(5).map(|r| show(r)).collect();
                        return Err(format!(
                            "{here}: {} records match, not {n}\n  expected {n} of: {}\n  actual{}:\n    {}",
                            got.len(),
                            show(c),
                            if got.len() > 5 { " (the first 5)" } else { "" },
                            if first.is_empty() { "(none)".to_owned() } else { first.join("\n    ") }
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Runs `program` on `scenario` and returns its trace, each record
/// checked against `schema`.
///
/// # Errors
/// The program cannot be linked to the scenario, the VM refused an input,
/// or it wrote a record the schema does not list (a gap in
/// `spec/semantics.md`).
pub fn trace(
    program: rpl_vm::Verified,
    scenario: Scenario,
    schema: &Schema,
) -> Result<Vec<Record>, String> {
    let m = program.module().clone();
    let mut runner =
        Runner::new(program, scenario, rpl_vm::Config::default()).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for _ in 0..runner.ticks() {
        for r in runner.step().records {
            let o = match serde_json::from_str(&r.to_json(&m)) {
                Ok(Json::Object(o)) => o,
                other => return Err(format!("a record is not a JSON object: {other:?}")),
            };
            schema.check(&o).map_err(|why| {
                format!(
                    "the VM wrote a record spec/semantics.md §2.10 does not list ({why}): {}",
                    Json::Object(o.clone())
                )
            })?;
            out.push(o);
        }
    }
    if let Some(e) = runner.errors.first() {
        return Err(format!("the run: {e}"));
    }
    Ok(out)
}

/// The text `--bless` writes: the headers, then every record of the run.
pub fn blessed(headers: &[String], records: &[Record]) -> String {
    let mut s =
        String::from("# Written by `rpl test --bless`: every record of the run, in order.\n");
    for h in headers {
        s.push_str(h);
        s.push('\n');
    }
    for r in records {
        s.push_str(&Json::Object(r.clone()).to_string());
        s.push('\n');
    }
    s
}

/// The `.expect` files under `dir`, recursively, sorted.
pub fn find(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    files_under(dir, "expect")
}

/// The files under `dir` whose name ends in `.ext`, recursively, sorted;
/// hidden folders, `target` and `node_modules` are skipped (`rpl test`,
/// `rpl fmt`). Symbolic links to folders are not followed: two links back
/// to a parent made 2^40 paths and a walk that did not end.
pub fn files_under(dir: &Path, ext: &str) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d)? {
            let entry = entry?;
            let p = entry.path();
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            // The entry's own type: a link is a link, not what it names.
            if entry.file_type()?.is_dir() {
                if !name.starts_with('.') && name != "target" && name != "node_modules" {
                    todo.push(p);
                }
            } else if p.extension().is_some_and(|x| x == ext) {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod walk_tests {
    use super::*;

    #[test]
    fn symlinked_folders_are_not_followed() {
        let d = std::env::temp_dir().join(format!("rpl-walk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("a")).unwrap();
        std::fs::write(d.join("a/x.expect"), "").unwrap();
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&d, d.join("a/up1")).unwrap();
            std::os::unix::fs::symlink(&d, d.join("a/up2")).unwrap();
        }
        let found = files_under(&d, "expect").unwrap();
        assert_eq!(found, vec![d.join("a/x.expect")]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
