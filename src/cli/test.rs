//! `rpl test`: runs programs against their `.expect` files
//! (`spec/expect.md`) and reports each mismatch with the expected and the
//! actual records; `--bless` writes the expectation of each program that
//! has none or fails.

use super::run::{load_program_with, load_scenario};
use super::{Color, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use rpl_harness::expect::{self, Expect, Schema};
use std::path::{Path, PathBuf};

/// What one `.expect` file came to.
enum Verdict {
    Passed { lines: usize, records: usize },
    Failed(String),
    Blessed { records: usize },
}

pub fn run(paths: &[PathBuf], bless: bool, color: Color) -> i32 {
    let paths = super::paths_or_here(paths);
    let mut files = Vec::new();
    for p in &paths {
        if p.is_dir() {
            match expect::find(p) {
                Ok(found) => files.extend(found),
                Err(e) => {
                    eprintln!("error: cannot read `{}`: {e}", p.display());
                    return EXIT_USAGE;
                }
            }
        } else if p.extension().is_some_and(|x| x == "expect") {
            files.push(p.clone());
        } else if p.extension().is_some_and(|x| x == "rpl") {
            files.push(p.with_extension("expect"));
        } else {
            eprintln!(
                "error: `{}` is not a folder, an `.expect` file or an `.rpl` program",
                p.display()
            );
            return EXIT_USAGE;
        }
    }
    if files.is_empty() {
        eprintln!("error: no `.expect` files under {}", show(&paths));
        return EXIT_USAGE;
    }
    let schema = Schema::builtin();
    let (mut passed, mut failed, mut blessed) = (0, 0, 0);
    for f in &files {
        match one(f, bless, color, schema) {
            Verdict::Passed { lines, records } => {
                passed += 1;
                println!("ok      {} ({lines} lines, {records} records)", f.display());
            }
            Verdict::Blessed { records } => {
                blessed += 1;
                println!("blessed {} ({records} records)", f.display());
            }
            Verdict::Failed(why) => {
                failed += 1;
                println!("FAIL    {}\n{why}", f.display());
            }
        }
    }
    println!(
        "test result: {passed} passed, {failed} failed{}",
        if bless {
            format!(", {blessed} blessed")
        } else {
            String::new()
        }
    );
    if failed > 0 {
        EXIT_ERRORS
    } else {
        EXIT_OK
    }
}

fn show(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| format!("`{}`", p.display()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs one `.expect` file (or blesses it).
fn one(path: &Path, bless: bool, color: Color, schema: &Schema) -> Verdict {
    let text = if path.is_file() {
        match super::read_input(path) {
            Ok(t) => Some(t),
            Err(e) => return Verdict::Failed(format!("  cannot read it: {e}")),
        }
    } else {
        None
    };
    // The expectation, or (blessing a program that has none) where it
    // goes: `NAME.rpl` and `NAME.toml` beside it.
    let parsed = match &text {
        Some(t) => match Expect::parse(path, t, schema) {
            Ok(e) => Some(e),
            Err(e) if !bless => return Verdict::Failed(format!("  {e}")),
            Err(_) => None,
        },
        None if bless => None,
        None => {
            return Verdict::Failed(format!(
                "  there is no `{}`: `rpl test --bless` writes one",
                path.display()
            ))
        }
    };
    let program = parsed
        .as_ref()
        .map_or_else(|| path.with_extension("rpl"), |e| e.program.clone());
    let scenario = parsed.as_ref().and_then(|e| e.scenario.clone());
    let headers = parsed
        .as_ref()
        .map(|e| e.headers.clone())
        .unwrap_or_default();
    let records = match run_program(&program, scenario.as_deref(), color, schema) {
        Ok(r) => r,
        Err(why) => return Verdict::Failed(format!("  {why}")),
    };
    let outcome = match &parsed {
        Some(e) => e.check(&records).map(|()| e.lines.len()),
        None => Err(String::new()),
    };
    match outcome {
        Ok(lines) => Verdict::Passed {
            lines,
            records: records.len(),
        },
        Err(_) if bless => match std::fs::write(path, expect::blessed(&headers, &records)) {
            Ok(()) => Verdict::Blessed {
                records: records.len(),
            },
            Err(e) => Verdict::Failed(format!("  cannot write it: {e}")),
        },
        Err(why) => Verdict::Failed(format!("  {why}")),
    }
}

/// The trace of `program` on `scenario` (or the one beside it, or the
/// defaults); compile and scenario errors are printed as `rpl run` does.
fn run_program(
    program: &Path,
    scenario: Option<&Path>,
    color: Color,
    schema: &Schema,
) -> Result<Vec<expect::Record>, String> {
    // Warnings are the program's business, not the test's: only what
    // fails is printed.
    let verified = load_program_with(program, color, false)
        .map_err(|_| format!("`{}` does not load (above)", program.display()))?;
    let (sc, _) = load_scenario(program, scenario, verified.module())
        .map_err(|_| "its scenario does not load (above)".to_owned())?;
    expect::trace(verified, sc, schema)
}
