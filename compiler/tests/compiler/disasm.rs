//! Golden listings of code generation: every program of `examples/` and
//! `tests/programs/ok/` compiles to the listing saved beside this file in
//! `disasm/` (`rpl disasm`'s text). A change to code generation shows here
//! as a diff to read; `RPL_BLESS=1 cargo test -p rpl-compiler --test
//! disasm` writes the new listings when the change is meant.

use std::path::{Path, PathBuf};

fn programs() -> Vec<(String, PathBuf)> {
    // Relative to the package (cargo runs tests there), so that the file
    // names in a listing do not depend on where the clone is.
    let root = Path::new("..");
    let mut out = Vec::new();
    for dir in ["examples", "tests/programs/ok"] {
        for p in crate::rpl_files::in_dir(&root.join(dir)) {
            let stem = p
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            out.push((format!("{dir}/{stem}.rpl"), p));
        }
    }
    out
}

fn golden(source: &str) -> PathBuf {
    let name = source.trim_end_matches(".rpl").replace('/', "__");
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/disasm")
        .join(format!("{name}.disasm"))
}

#[test]
fn code_generation_matches_the_saved_listings() {
    let bless = std::env::var_os("RPL_BLESS").is_some();
    let mut stale = Vec::new();
    let mut n = 0;
    for (name, path) in programs() {
        let (sources, diags) = rpl_compiler::sources::Sources::load_in(
            &path,
            std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")),
        )
        .expect("the program reads");
        let compiled = rpl_compiler::compile_sources(&sources, diags)
            .unwrap_or_else(|d| panic!("{name} does not compile: {d:?}"));
        let mut module = compiled.module;
        // The listing names the file as given, independent of where the
        // repository is.
        module.source_name = name.clone();
        let listing = rpl_bytecode::disasm::disassemble(&module);
        let file = golden(&name);
        n += 1;
        if bless {
            std::fs::write(&file, &listing).expect("bless");
            continue;
        }
        match std::fs::read_to_string(&file) {
            Ok(saved) if saved == listing => {}
            Ok(saved) => {
                let first = saved
                    .lines()
                    .zip(listing.lines())
                    .position(|(a, b)| a != b)
                    .unwrap_or(saved.lines().count().min(listing.lines().count()));
                stale.push(format!(
                    "{name}: differs from {} at line {}:\n    saved: {}\n    now:   {}",
                    file.display(),
                    first + 1,
                    saved.lines().nth(first).unwrap_or("<end>"),
                    listing.lines().nth(first).unwrap_or("<end>")
                ));
            }
            Err(_) => stale.push(format!("{name}: no saved listing {}", file.display())),
        }
    }
    assert!(n >= 15, "only {n} programs");
    assert!(
        stale.is_empty(),
        "{} listings differ (RPL_BLESS=1 to accept):\n{}",
        stale.len(),
        stale.join("\n")
    );
}

/// A listing that is not saved is an error, not a pass.
#[test]
fn every_saved_listing_has_its_program() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/disasm");
    let wanted: Vec<PathBuf> = programs().iter().map(|(n, _)| golden(n)).collect();
    for e in std::fs::read_dir(dir).expect("tests/disasm") {
        let p = e.expect("entry").path();
        assert!(wanted.contains(&p), "{} has no program", p.display());
    }
}
