//! `rpl fmt`'s driver: each file formatted (`rpl_compiler::formatter`),
//! written back or only compared, and what happened to it.

use std::path::{Path, PathBuf};

/// What formatting did to one file.
#[derive(Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Already formatted.
    Same,
    /// Formatted differently: rewritten, or with `check` only found.
    Changed,
    /// Not formatted, and why (text that does not parse is left alone).
    Refused(String),
}

/// A file that could not be read or written.
#[derive(Debug)]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// Whether it was the write that failed (else the read).
    pub writing: bool,
    /// The cause.
    pub error: String,
}

/// Formats each of `files`, read with `read` (the CLI's bounded reader:
/// regular files of bounded size only), rewriting those that change
/// unless `check`; stops at the first file it cannot read or write.
pub fn format_files(
    files: &[PathBuf],
    check: bool,
    read: &dyn Fn(&Path) -> Result<String, String>,
) -> Result<Vec<Outcome>, FileError> {
    files.iter().map(|f| format_file(f, check, read)).collect()
}

fn format_file(
    f: &Path,
    check: bool,
    read: &dyn Fn(&Path) -> Result<String, String>,
) -> Result<Outcome, FileError> {
    let failed = |writing, error| FileError {
        path: f.to_path_buf(),
        writing,
        error,
    };
    let text = read(f).map_err(|e| failed(false, e))?;
    let formatted = match rpl_compiler::formatter::format(&text) {
        Ok(t) => t,
        Err(why) => return Ok(Outcome::Refused(why.to_string())),
    };
    if formatted == text {
        return Ok(Outcome::Same);
    }
    if !check {
        std::fs::write(f, &formatted).map_err(|e| failed(true, e.to_string()))?;
    }
    Ok(Outcome::Changed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(p: &Path) -> Result<String, String> {
        std::fs::read_to_string(p).map_err(|e| e.to_string())
    }

    #[test]
    fn a_file_is_rewritten_compared_or_refused() {
        let dir = std::env::temp_dir().join(format!("rpl-ide-fmt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (messy, neat, broken) = (dir.join("a.rpl"), dir.join("b.rpl"), dir.join("c.rpl"));
        std::fs::write(&messy, "var   x: int = 1;\n").unwrap();
        std::fs::write(&neat, "var x: int = 1;\n").unwrap();
        std::fs::write(&broken, "var x: = ;\n").unwrap();
        let files = [messy.clone(), neat, broken];
        let got = format_files(&files, true, &read).unwrap();
        assert_eq!(got[..2], [Outcome::Changed, Outcome::Same]);
        assert!(matches!(got[2], Outcome::Refused(_)), "{got:?}");
        assert_eq!(
            std::fs::read_to_string(&messy).unwrap(),
            "var   x: int = 1;\n"
        );
        format_files(&files[..1], false, &read).unwrap();
        assert_eq!(
            std::fs::read_to_string(&messy).unwrap(),
            "var x: int = 1;\n"
        );
        let gone = format_files(&[dir.join("none.rpl")], true, &read).unwrap_err();
        assert!(!gone.writing);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
