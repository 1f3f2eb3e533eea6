//! Conformance: `spec/conformance/NAME.expect` files, run through the
//! user's command, `rpl test spec/conformance` (`harness/src/expect.rs`, the
//! format in `spec/expect.md`). Each lists trace records the run of
//! `NAME.rpl` on `NAME.toml` must produce; every line and every record
//! the runs write is checked against the trace schema of
//! `spec/semantics.md` §2.10.

use crate::common;
use common::{rpl, tmp};
use rpl_harness::expect::{ticked, Expect, Schema};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn expect_files() -> Vec<PathBuf> {
    rpl_harness::expect::find(&root().join("spec/conformance")).expect("spec/conformance")
}

#[test]
fn conformance() {
    let o = rpl(&["test", "spec/conformance"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}");
    let n = expect_files().len();
    assert!(n >= 20, "{n} conformance files");
    assert!(
        out.contains(&format!("test result: {n} passed, 0 failed")),
        "{out}"
    );
}

#[test]
fn the_schema_has_every_kind_of_record() {
    let s = Schema::builtin();
    for kind in [
        "event", "rule", "state", "call", "fault", "ticket", "op", "hook",
    ] {
        assert!(s.fields.contains_key(kind), "{kind}: {:?}", s.fields.keys());
    }
    assert!(s.values[&("state".to_owned(), "to".to_owned())].contains("running"));
}

/// Issue 33: `rpl test` refused a `ticket` record with `"action": "timed
/// out"`, which the VM writes and §2.10 documents. The enumerated values
/// `rpl test` checks come from the VM's own enums, and the spec's table
/// names exactly those, so neither can drift from what the VM writes.
#[test]
fn the_schema_takes_its_values_from_the_vm_and_the_spec_agrees() {
    let spec = Schema::parse(include_str!("../../spec/semantics.md"));
    for (kind, field, names) in rpl_harness::expect::vm_values() {
        let key = (kind.to_owned(), field.to_owned());
        assert_eq!(
            spec.values.get(&key),
            Some(&names),
            "§2.10's `{kind}` `{field}`"
        );
    }
    let s = Schema::builtin();
    let rec: serde_json::Map<String, serde_json::Value> = serde_json::from_str(
        r#"{"tick": 6, "kind": "ticket", "behaviour": "W", "ticket": 1, "action": "timed out"}"#,
    )
    .unwrap();
    assert_eq!(s.check(&rec), Ok(()));
    // A rule's action is not a ticket's: one field name, two sets.
    let rec: serde_json::Map<String, serde_json::Value> = serde_json::from_str(
        r#"{"tick": 6, "kind": "rule", "rule": 0, "handler": 0, "event": "E", "action": "timed out"}"#,
    )
    .unwrap();
    assert!(s.check(&rec).is_err());
}

/// Every program in `spec/conformance/` is run by an `.expect` file, and
/// the conformance files `spec/semantics.md` names are exactly those
/// there are, so a test can neither go missing nor sit unnamed.
#[test]
fn every_program_and_every_named_test_exists() {
    let schema = Schema::builtin();
    let files = expect_files();
    let mut run: BTreeSet<PathBuf> = BTreeSet::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("read");
        let e = Expect::parse(f, &text, schema).unwrap_or_else(|e| panic!("{e}"));
        run.insert(std::fs::canonicalize(&e.program).expect("the program exists"));
    }
    for entry in std::fs::read_dir(root().join("spec/conformance")).expect("dir") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|x| x == "rpl") {
            let p = std::fs::canonicalize(&p).expect("canonical");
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

/// Lines that could never match are refused.
#[test]
fn malformed_lines_are_refused() {
    let schema = Schema::builtin();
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
    for (text, why) in cases {
        match Expect::parse(Path::new("case.expect"), text, schema) {
            Ok(_) => panic!("{text:?} was accepted"),
            Err(e) => assert!(e.contains(why), "{text:?}: {e}"),
        }
    }
}

const PROG: &str =
    "@Go;\nextern fn mark(n: int);\n$W { mark(1); wait 20ms; mark(2); }\n#@Go { join $W; }\n";
const SCEN: &str = "[run]\nperiod = \"10ms\"\nticks = 6\n[[at]]\nt = \"10ms\"\nemit = \"Go\"\n";

fn project(name: &str, expect: Option<&str>) -> PathBuf {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join("p.rpl"), PROG).expect("write");
    std::fs::write(dir.join("p.toml"), SCEN).expect("write");
    if let Some(e) = expect {
        std::fs::write(dir.join("p.expect"), e).expect("write");
    }
    dir
}

#[test]
fn a_mismatch_shows_the_expected_and_the_actual_records() {
    let dir = project(
        "mismatch",
        Some("{\"tick\":1,\"kind\":\"call\",\"fn\":\"mark\",\"args\":[1]}\n{\"tick\":2,\"kind\":\"call\",\"fn\":\"mark\",\"args\":[2]}\n"),
    );
    let o = rpl(&["test", dir.to_str().expect("utf-8")]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("FAIL"), "{out}");
    assert!(out.contains("p.expect:2: no record matches"), "{out}");
    assert!(
        out.contains("expected: {\"args\":[2],\"fn\":\"mark\",\"kind\":\"call\",\"tick\":2}"),
        "{out}"
    );
    // The actual record it should have matched: at tick 3.
    assert!(
        out.contains("\"args\":[2]") && out.contains("\"tick\":3"),
        "{out}"
    );
    assert!(out.contains("test result: 0 passed, 1 failed"), "{out}");
}

#[test]
fn bless_writes_an_expectation_that_then_passes() {
    let dir = project("bless", None);
    let d = dir.to_str().expect("utf-8");
    let program = dir.join("p.rpl");
    let p = program.to_str().expect("utf-8");
    // Without one, the program fails and says how to get one.
    let o = rpl(&["test", p]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("--bless"), "{out}");
    let o = rpl(&["test", "--bless", p]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("blessed"), "{out}");
    let text = std::fs::read_to_string(dir.join("p.expect")).expect("written");
    assert!(text.contains("\"fn\":\"mark\""), "{text}");
    let o = rpl(&["test", d]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("test result: 1 passed, 0 failed"), "{out}");
    // A change to the program is caught by the blessed file.
    std::fs::write(&program, PROG.replace("mark(2)", "mark(3)")).expect("write");
    let o = rpl(&["test", d]);
    assert_eq!(o.status.code(), Some(1));
    // A passing file is left alone by --bless.
    std::fs::write(&program, PROG).expect("write");
    std::fs::write(
        dir.join("p.expect"),
        "# mine\n{\"tick\":1,\"kind\":\"call\",\"fn\":\"mark\"}\n",
    )
    .expect("write");
    let o = rpl(&["test", "--bless", d]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(dir.join("p.expect")).expect("read"),
        "# mine\n{\"tick\":1,\"kind\":\"call\",\"fn\":\"mark\"}\n"
    );
}

#[test]
fn bad_arguments_are_usage_errors() {
    let o = rpl(&["test", "Cargo.toml"]);
    assert_eq!(o.status.code(), Some(2));
    let dir = tmp("empty-tests");
    std::fs::create_dir_all(&dir).expect("dir");
    let o = rpl(&["test", dir.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no `.expect` files"));
}
