//! `rpl fmt`: formats `.rpl` files in place (the driver is `rpl_ide::fmt`),
//! or with `--check` lists those that would change and fails.

use super::{EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use rpl_ide::fmt::Outcome;
use std::path::PathBuf;

pub fn run(paths: &[PathBuf], check: bool) -> i32 {
    let paths = super::paths_or_here(paths);
    let mut files = Vec::new();
    for p in &paths {
        if !p.is_dir() {
            files.push(p.clone());
            continue;
        }
        match rpl_harness::expect::files_under(p, "rpl") {
            Ok(found) => files.extend(found),
            Err(e) => {
                eprintln!("error: cannot read `{}`: {e}", p.display());
                return EXIT_USAGE;
            }
        }
    }
    let outcomes = match rpl_ide::fmt::format_files(&files, check, &|f| super::read_input(f)) {
        Ok(o) => o,
        Err(e) => {
            let what = if e.writing { "write" } else { "read" };
            eprintln!("error: cannot {what} `{}`: {}", e.path.display(), e.error);
            return EXIT_USAGE;
        }
    };
    let (mut changed, mut refused) = (Vec::new(), 0usize);
    for (f, outcome) in files.iter().zip(outcomes) {
        match outcome {
            Outcome::Same => {}
            Outcome::Changed => changed.push(f),
            Outcome::Refused(why) => {
                eprintln!(
                    "error: `{}` is left as it is: {why} (`rpl check` says where)",
                    f.display()
                );
                refused += 1;
            }
        }
    }
    if check {
        for f in &changed {
            println!("would reformat {}", f.display());
        }
    } else {
        for f in &changed {
            println!("formatted {}", f.display());
        }
    }
    eprintln!(
        "{} file{} {}, {} of {} {}",
        changed.len(),
        if changed.len() == 1 { "" } else { "s" },
        if check { "would change" } else { "changed" },
        files.len() - changed.len() - refused,
        files.len(),
        "already formatted"
    );
    if refused > 0 || (check && !changed.is_empty()) {
        EXIT_ERRORS
    } else {
        EXIT_OK
    }
}
