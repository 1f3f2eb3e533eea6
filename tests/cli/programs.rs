//! The program corpus: every `.rpl` file under `tests/programs/ok/`,
//! `tests/programs/err/` and `examples/` is checked, and the diagnostics it
//! produces must be exactly the ones its annotations name.
//!
//! An annotation is a comment `//~ CODE [CODE...]` on the line the
//! diagnostic points at, or `//~^ CODE` for the line above (one `^` per
//! line). Files under `ok/` and `examples/` must have no errors; files under
//! `err/` must have at least one.

use rpl::compiler::diagnostic::line_col;
use std::path::{Path, PathBuf};

fn rpl_files(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", root.display()))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "rpl"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no .rpl files in {dir}");
    files
}

/// `(line, code)` pairs the annotations of `source` expect, sorted.
fn expected(source: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in source.lines().enumerate() {
        let Some(at) = line.find("//~") else { continue };
        let rest = &line[at + 3..];
        let ups = rest.chars().take_while(|&c| c == '^').count();
        let target = i + 1 - ups;
        for code in rest[ups..].split_whitespace() {
            assert!(
                rpl::Code::parse(code).is_some(),
                "line {}: `{code}` is not a diagnostic code",
                i + 1
            );
            out.push((target, code.to_owned()));
        }
    }
    out.sort();
    out
}

/// Checks one file, and the files it imports, against their annotations;
/// returns a failure report. Diagnostics are keyed by file and line.
fn run(path: &Path, must_fail: bool) -> Option<String> {
    let (sources, load_diags) =
        rpl::compiler::sources::Sources::load_in(path, std::path::Path::new("tests/programs"))
            .expect("readable corpus file");
    let checked = rpl::compiler::check_sources(&sources, load_diags);
    let place = |d: &rpl::Diagnostic| {
        let (i, r) = sources.local(d.span);
        let line = line_col(sources.file_text(i), r.start).0;
        (sources.files()[i].name.clone(), line, d.code.to_string())
    };
    let mut actual: Vec<(String, usize, String)> = checked.diagnostics.iter().map(place).collect();
    actual.sort();
    let mut want: Vec<(String, usize, String)> = Vec::new();
    for (i, f) in sources.files().iter().enumerate() {
        let text = sources.file_text(i);
        want.extend(
            expected(text)
                .into_iter()
                .map(|(l, c)| (f.name.clone(), l, c)),
        );
    }
    want.sort();
    let mut problems = Vec::new();
    if must_fail && !checked.has_errors() {
        problems.push("expected at least one error".to_owned());
    }
    if !must_fail && checked.has_errors() {
        problems.push("expected no errors".to_owned());
    }
    if actual != want {
        let missing: Vec<_> = want.iter().filter(|w| !actual.contains(w)).collect();
        let extra: Vec<String> = checked
            .diagnostics
            .iter()
            .filter(|d| !want.contains(&place(d)))
            .map(|d| {
                let (i, r) = sources.local(d.span);
                let mut local = d.clone();
                local.span = rpl::Span::new(r.start, r.end);
                local.labels.clear();
                local.render_plain(&sources.files()[i].name, sources.file_text(i))
            })
            .collect();
        problems.push(format!(
            "annotations do not match\n  expected: {want:?}\n  actual:   {actual:?}\n  missing: {missing:?}\n  unexpected:\n{}",
            extra.join("\n")
        ));
    }
    for d in &checked.diagnostics {
        if d.span.end as usize > sources.text().len() || d.span.start > d.span.end {
            problems.push(format!("span {:?} outside the files", d.span));
        }
    }
    (!problems.is_empty()).then(|| format!("{}:\n{}", path.display(), problems.join("\n")))
}

fn run_dir(dir: &str, must_fail: bool) {
    let failures: Vec<String> = rpl_files(dir)
        .iter()
        .filter_map(|p| run(p, must_fail))
        .collect();
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}

#[test]
fn valid_programs_check_clean() {
    run_dir("tests/programs/ok", false);
}

#[test]
fn examples_check_clean() {
    run_dir("examples", false);
}

#[test]
fn invalid_programs_give_exactly_their_annotated_diagnostics() {
    run_dir("tests/programs/err", true);
}

#[test]
fn every_error_code_is_exercised_by_the_corpus() {
    let mut seen = std::collections::BTreeSet::new();
    for dir in ["tests/programs/err", "tests/programs/ok"] {
        for p in rpl_files(dir) {
            let src = std::fs::read_to_string(&p).expect("readable");
            seen.extend(expected(&src).into_iter().map(|(_, c)| c));
        }
    }
    // E0013 needs a 64 MiB file; the parser's unit tests cover it. E0015
    // is an internal compiler error: no program should produce it.
    let missing: Vec<&str> = rpl::Code::ALL
        .iter()
        .map(|c| c.as_str())
        .filter(|c| !seen.contains(*c) && *c != "E0013" && *c != "E0015")
        .collect();
    assert!(missing.is_empty(), "codes with no corpus file: {missing:?}");
}
