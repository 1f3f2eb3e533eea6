//! The repository's programs, for the tests that run over all of them
//! (the formatter's, the tree-sitter grammar's, the golden listings', the
//! assembler's round trip): one walk, in one order.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The `.rpl` files directly in `dir`, sorted by path.
pub fn in_dir(dir: &Path) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "rpl"))
        .collect();
    paths.sort();
    paths
}

/// The `.rpl` files in each of `dirs` under `root` and in their
/// subfolders, sorted by path; a folder that is not there is skipped.
pub fn under(root: &Path, dirs: &[&str]) -> Vec<PathBuf> {
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).expect("dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rpl") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    for d in dirs {
        if root.join(d).is_dir() {
            walk(&root.join(d), &mut files);
        }
    }
    files.sort();
    files
}
