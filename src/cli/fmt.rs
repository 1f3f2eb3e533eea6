//! `rpl fmt`: formats `.rpl` files in place (`rpl_compiler::formatter`),
//! or with `--check` lists those that would change and fails.

use super::{EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use std::path::{Path, PathBuf};

fn rpl_files(p: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if p.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(p)?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()?;
        entries.sort();
        for e in entries {
            let name = e
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if e.is_dir() && (name.starts_with('.') || name == "target" || name == "node_modules") {
                continue;
            }
            if e.is_dir() || e.extension().is_some_and(|x| x == "rpl") {
                rpl_files(&e, out)?;
            }
        }
    } else {
        out.push(p.to_path_buf());
    }
    Ok(())
}

pub fn run(paths: &[PathBuf], check: bool) -> i32 {
    let paths = if paths.is_empty() {
        vec![PathBuf::from(".")]
    } else {
        paths.to_vec()
    };
    let mut files = Vec::new();
    for p in &paths {
        if let Err(e) = rpl_files(p, &mut files) {
            eprintln!("error: cannot read `{}`: {e}", p.display());
            return EXIT_USAGE;
        }
    }
    let (mut changed, mut refused) = (Vec::new(), 0usize);
    for f in &files {
        let text = match super::read_input(f) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: cannot read `{}`: {e}", f.display());
                return EXIT_USAGE;
            }
        };
        let Some(formatted) = rpl_compiler::formatter::format(&text) else {
            eprintln!(
                "error: `{}` does not lex (`rpl check` says where); it is left as it is",
                f.display()
            );
            refused += 1;
            continue;
        };
        if formatted != text {
            if !check {
                if let Err(e) = std::fs::write(f, &formatted) {
                    eprintln!("error: cannot write `{}`: {e}", f.display());
                    return EXIT_USAGE;
                }
            }
            changed.push(f);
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
