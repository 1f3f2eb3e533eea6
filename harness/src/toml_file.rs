//! What every TOML file RPL reads shares (scenarios here, binding files in
//! the bridge): one error type that names the file, the line and the key,
//! and offsets mapped to lines.

use std::fmt;

/// A problem in a TOML file: where and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileError {
    /// The file, as named on the command line.
    pub file: String,
    /// The 1-based line of the key.
    pub line: usize,
    /// The key, as a path (`at[3].t`, `sensors.battery.type`); empty for
    /// the file as a whole.
    pub key: String,
    /// What is wrong with it.
    pub message: String,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        } else {
            write!(
                f,
                "{}:{}: `{}`: {}",
                self.file, self.line, self.key, self.message
            )
        }
    }
}

impl std::error::Error for FileError {}

/// A file's text with its newlines indexed: an offset's line by binary
/// search (counting from the start for each of 40,000 `[[at]]` tables was
/// quadratic).
pub struct TomlText<'a> {
    /// The file, as named on the command line.
    pub file: &'a str,
    /// Its text.
    pub text: &'a str,
    newlines: Vec<usize>,
}

impl<'a> TomlText<'a> {
    /// `text`, read from `file`.
    pub fn new(file: &'a str, text: &'a str) -> TomlText<'a> {
        TomlText {
            file,
            text,
            newlines: text.match_indices('\n').map(|(i, _)| i).collect(),
        }
    }

    /// The 1-based line of byte `offset` (the last line past the end).
    pub fn line(&self, offset: usize) -> usize {
        let offset = offset.min(self.text.len());
        self.newlines.partition_point(|&n| n < offset) + 1
    }

    /// An error at byte `offset`, about `key`.
    pub fn err(&self, offset: usize, key: &str, message: impl Into<String>) -> FileError {
        FileError {
            file: self.file.to_owned(),
            line: self.line(offset),
            key: key.to_owned(),
            message: message.into(),
        }
    }

    /// The error for text the `toml` crate could not read, at its span.
    pub fn not_toml(&self, e: &toml::de::Error) -> FileError {
        let at = e.span().map_or(0, |s| s.start);
        self.err(at, "", format!("not valid TOML: {}", e.message().trim()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_map_to_lines_and_errors_name_file_line_and_key() {
        let t = TomlText::new("a.toml", "x = 1\n[run]\nperiod = \"1s\"\n");
        assert_eq!(
            (t.line(0), t.line(6), t.line(12), t.line(999)),
            (1, 2, 3, 4)
        );
        assert_eq!(
            t.err(12, "run.period", "must be a duration").to_string(),
            "a.toml:3: `run.period`: must be a duration"
        );
        let bad = toml::from_str::<toml::Table>("[run\n").unwrap_err();
        let e = TomlText::new("b.toml", "[run\n").not_toml(&bad);
        assert_eq!((e.line, e.key.as_str()), (1, ""));
        assert!(e.to_string().starts_with("b.toml:1: not valid TOML"), "{e}");
    }
}
