//! The files of a program: the one it is compiled from and every file it
//! imports (`import "nav.rpl";`), read once each and laid end to end in one
//! text, so that the parser, the checks and the code generator work on a
//! single source whose spans still name their file.
//!
//! Order: an imported file comes before the file that imports it, in the
//! order of the imports (a depth-first walk), so that the types and
//! constants a file imports are declared above it. A file imported twice,
//! or in a cycle, is read once. Paths are relative to the importing file.

use crate::diagnostic::{Code, Diagnostic, LineIndex};
use crate::lexer::{Lexer, Token};
use crate::span::Span;
use codespan_reporting::term::{self, termcolor::WriteColor};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// One file's place in the joined text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SourceFile {
    /// Its name as the importer wrote it, joined to the importer's
    /// directory (the main file: as given).
    pub name: String,
    /// Its bytes in [`Sources::text`]: `start..end`, its own text and the
    /// newline the joining adds when it does not end with one.
    pub start: usize,
    pub end: usize,
    /// The joined text's line on which it starts (1-based).
    pub first_line: u32,
}

/// A program's files, joined.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Sources {
    text: String,
    files: Vec<SourceFile>,
    /// Whether imports were resolved (by [`Sources::load`]); a single
    /// text given as is cannot follow them.
    resolved: bool,
    /// Newlines in `text` so far: each file's first line without counting
    /// the joined text again (which made many imports quadratic).
    lines: u32,
}

/// Why the main file could not be read.
#[derive(Debug)]
pub enum ReadError {
    Io(std::io::Error),
    /// Not UTF-8: the offset of the first bad byte.
    NotUtf8(usize),
}

impl Sources {
    /// Renders `diags` (as `diagnostic::render_all` does) with each one
    /// shown in the file its span is in.
    pub fn render(&self, diags: &[Diagnostic], out: &mut dyn WriteColor) -> std::io::Result<()> {
        let mut files = codespan_reporting::files::SimpleFiles::new();
        for (i, f) in self.files().iter().enumerate() {
            files.add(f.name.clone(), self.file_text(i).to_owned());
        }
        let config = term::Config::default();
        for d in diags.iter().take(crate::diagnostic::MAX_SHOWN) {
            let cs = d.to_codespan_in(|s| self.local(s));
            term::emit_to_write_style(out, &config, &files, &cs).map_err(std::io::Error::other)?;
        }
        crate::diagnostic::not_shown(diags, out)
    }

    /// Where `span` is, as (file, line, column) for one-line formats.
    pub fn place(&self, span: Span) -> (String, usize, usize) {
        let (i, r) = self.local(span);
        let (line, col) = LineIndex::new(self.file_text(i)).line_col(r.start);
        (self.files()[i].name.clone(), line, col)
    }

    /// One text, named `name`, whose imports are not followed (an import
    /// in it is `E0113`).
    pub fn single(name: &str, text: &str) -> Sources {
        let mut s = Sources::default();
        s.push(name, text);
        s
    }

    /// Reads `main` and, recursively, every file it imports. An import that
    /// cannot be read is a diagnostic at its path in the importing file;
    /// the rest of the program is still checked.
    ///
    /// # Errors
    /// The main file cannot be read.
    ///
    /// Imports stay inside the import root, by default the main file's
    /// folder and the folders under it ([`Sources::load_in`] names
    /// another): an import that resolves outside it (`../../etc/passwd`)
    /// is not read, and is an error at its path.
    pub fn load(main: &Path) -> Result<(Sources, Vec<Diagnostic>), ReadError> {
        Ok(Sources::load_main(main, read(main)?))
    }

    /// [`Sources::load`], imports kept inside `root`'s folder tree.
    ///
    /// # Errors
    /// The main file cannot be read.
    pub fn load_in(main: &Path, root: &Path) -> Result<(Sources, Vec<Diagnostic>), ReadError> {
        Ok(Sources::load_main_in(main, read(main)?, root))
    }

    /// [`Sources::load`] for a main file already read (its `text`).
    pub fn load_main(main: &Path, text: String) -> (Sources, Vec<Diagnostic>) {
        let root = main.parent().unwrap_or(Path::new("")).to_path_buf();
        Sources::load_main_in(main, text, &root)
    }

    /// [`Sources::load_in`] for a main file already read (its `text`).
    pub fn load_main_in(main: &Path, text: String, root: &Path) -> (Sources, Vec<Diagnostic>) {
        let mut s = Sources {
            resolved: true,
            ..Sources::default()
        };
        let mut diags = Vec::new();
        s.walk(main, text, root, &mut diags);
        (s, diags)
    }

    /// Appends the files `text` (the file at `main`) imports, depth first,
    /// then it. The walk keeps its own stack, so that a chain of any length
    /// does not overflow the thread's (it did at 16,000 imports), and a set
    /// of the files seen; it stops reading once the files together pass
    /// the source limit, at the import that would pass it.
    fn walk(&mut self, main: &Path, text: String, root: &Path, diags: &mut Vec<Diagnostic>) {
        let root_dir = if root.as_os_str().is_empty() {
            Path::new(".")
        } else {
            root
        };
        let root_c = lexical(&absolute(root_dir));
        struct Frame {
            name: String,
            dir: PathBuf,
            text: String,
            imports: std::vec::IntoIter<(String, Range<usize>)>,
            /// Imports that could not be read: (file, range, why).
            failed: Vec<(String, Range<usize>, String)>,
        }
        let frame = |name: String, path: &Path, text: String| Frame {
            name,
            dir: path.parent().unwrap_or(Path::new("")).to_path_buf(),
            imports: imports(&text).into_iter(),
            text,
            failed: Vec::new(),
        };
        let mut seen = std::collections::BTreeSet::from([canonical(main)]);
        let mut total = text.len();
        let mut stack = vec![frame(main.display().to_string(), main, text)];
        while let Some(top) = stack.last_mut() {
            let Some((path_text, range)) = top.imports.next() else {
                let Some(done) = stack.pop() else { break };
                // Where this file starts, for the spans of its diagnostics,
                // which are reported against the joined text.
                let start = self.push(&done.name, &done.text);
                for (file, range, why) in done.failed {
                    diags.push(
                        Diagnostic::error(
                            Code::ImportFailed,
                            Span::new(start + range.start, start + range.end),
                            format!("cannot read the imported file `{file}`: {why}"),
                        )
                        .with_help("the path is relative to the file that imports it"),
                    );
                }
                continue;
            };
            let p = top.dir.join(&path_text);
            let name = p.display().to_string();
            // Where it really is (links followed), or for a file that is
            // not there, its path with `..` taken away.
            let real = std::fs::canonicalize(&p).unwrap_or_else(|_| lexical(&absolute(&p)));
            if !real.starts_with(&root_c) {
                top.failed.push((
                    name,
                    range,
                    format!(
                        "it is outside the import root `{}` (imports stay in the main file's folder tree; `--import-root DIR` allows a wider one)",
                        root_dir.display()
                    ),
                ));
                continue;
            }
            if !seen.insert(canonical(&p)) {
                continue;
            }
            match read(&p) {
                Ok(t) if total + t.len() > crate::parser::MAX_SOURCE_BYTES => {
                    top.failed.push((
                        name,
                        range,
                        format!(
                            "the program's files together would pass the source limit of {} bytes",
                            crate::parser::MAX_SOURCE_BYTES
                        ),
                    ));
                }
                Ok(t) => {
                    total += t.len();
                    stack.push(frame(name, &p, t));
                }
                Err(e) => {
                    let why = match e {
                        ReadError::Io(e) => e.to_string(),
                        ReadError::NotUtf8(at) => {
                            format!("it is not UTF-8 text (invalid byte at offset {at})")
                        }
                    };
                    top.failed.push((name, range, why));
                }
            }
        }
    }

    /// Appends one file; returns where it starts. Files after the first
    /// start on a line of their own.
    fn push(&mut self, name: &str, text: &str) -> usize {
        if !self.text.is_empty() && !self.text.ends_with('\n') {
            self.text.push('\n');
            self.lines += 1;
            if let Some(f) = self.files.last_mut() {
                f.end = self.text.len();
            }
        }
        let start = self.text.len();
        let first_line = self.lines + 1;
        self.text.push_str(text);
        self.lines += text.bytes().filter(|&b| b == b'\n').count() as u32;
        self.files.push(SourceFile {
            name: name.to_owned(),
            start,
            end: self.text.len(),
            first_line,
        });
        start
    }

    /// Each file's byte range in the joined text, for the parser.
    pub fn parts(&self) -> Vec<(usize, usize)> {
        self.files.iter().map(|f| (f.start, f.end)).collect()
    }

    /// The joined text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The files, in the order they are joined (the main file last).
    pub fn files(&self) -> &[SourceFile] {
        &self.files
    }

    /// The main file's name.
    pub fn main_name(&self) -> &str {
        self.files.last().map_or("<source>", |f| f.name.as_str())
    }

    /// Whether imports were followed.
    pub fn resolved(&self) -> bool {
        self.resolved
    }

    /// The file that holds byte `offset` of the joined text.
    pub fn file_at(&self, offset: usize) -> usize {
        self.files
            .partition_point(|f| f.end <= offset)
            .min(self.files.len().saturating_sub(1))
    }

    /// `span` in its own file: the file's index and the byte range there.
    pub fn local(&self, span: Span) -> (usize, Range<usize>) {
        let i = self.file_at(span.start as usize);
        let f = &self.files[i];
        let s = (span.start as usize).saturating_sub(f.start);
        let e = (span.end as usize).saturating_sub(f.start).max(s);
        (i, s..e.min(f.end - f.start))
    }

    /// The text of file `i`.
    pub fn file_text(&self, i: usize) -> &str {
        let f = &self.files[i];
        &self.text[f.start..f.end]
    }
}

/// The `import "..."` paths of a text and their ranges, from its tokens (so
/// that an import in a comment or a string is not one).
fn imports(text: &str) -> Vec<(String, Range<usize>)> {
    let mut out = Vec::new();
    let mut lexer = Lexer::new(text);
    let mut after_import = false;
    for (start, tok, end) in lexer.by_ref().flatten() {
        if let (true, Token::Str(p)) = (after_import, &tok) {
            out.push((p.clone(), start..end));
        }
        after_import = tok == Token::Import;
    }
    out
}

fn read(path: &Path) -> Result<String, ReadError> {
    let bytes =
        read_bounded(path, crate::parser::MAX_SOURCE_BYTES as u64).map_err(ReadError::Io)?;
    String::from_utf8(bytes).map_err(|e| ReadError::NotUtf8(e.utf8_error().valid_up_to()))
}

/// Reads a regular file of at most `limit` bytes. The limit holds while
/// reading, not by the size the file reports: a device reports 0
/// (`/dev/zero` would take all memory), and a FIFO, a socket or a device
/// may block or never end, so anything but a regular file is refused
/// before it is opened for reading.
///
/// # Errors
/// Not a regular file, over `limit`, or the OS's error.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::other(
            "it is not a regular file (a device, a FIFO or a directory is not read)",
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "it is over the limit of {limit} bytes"
        )));
    }
    Ok(bytes)
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// `p` made absolute against the current folder, links followed as far
/// as the path exists.
fn absolute(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    // The longest part that exists, canonical, then the rest as written.
    let mut head = p.to_path_buf();
    let mut tail = Vec::new();
    while let Some(name) = head.file_name().map(|n| n.to_owned()) {
        head.pop();
        tail.push(name);
        if let Ok(c) = std::fs::canonicalize(if head.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &head
        }) {
            let mut out = c;
            for t in tail.iter().rev() {
                out.push(t);
            }
            return out;
        }
    }
    std::env::current_dir()
        .map(|d| d.join(p))
        .unwrap_or_else(|_| p.to_path_buf())
}

/// `p` with `.` and `..` taken away as written (no links followed).
fn lexical(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_are_bounded_while_reading_and_only_of_regular_files() {
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let d = std::env::temp_dir().join(format!("rpl-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("big.rpl");
        std::fs::write(&f, vec![b' '; 11]).unwrap();
        assert!(read_bounded(&f, 10)
            .unwrap_err()
            .to_string()
            .contains("over the limit of 10"));
        assert_eq!(read_bounded(&f, 11).unwrap().len(), 11);
        assert!(read_bounded(&d, 10).is_err(), "a directory");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Issue 33: an import is resolved against the folder of the file that
    /// writes it, not the main file's (a planted bug resolving against the
    /// importer's importer was caught only by the CLI's tests).
    #[test]
    fn an_import_is_relative_to_its_own_file() {
        let d = std::env::temp_dir().join(format!("rpl-rel-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("sub")).unwrap();
        std::fs::write(d.join("main.rpl"), "import \"sub/b.rpl\";\n").unwrap();
        std::fs::write(d.join("sub/b.rpl"), "import \"c.rpl\";\n").unwrap();
        std::fs::write(d.join("sub/c.rpl"), "const RIGHT: int = 1;\n").unwrap();
        std::fs::write(d.join("c.rpl"), "const WRONG: int = 2;\n").unwrap();
        let (s, diags) = Sources::load(&d.join("main.rpl")).unwrap();
        assert!(diags.is_empty(), "{diags:?}");
        assert!(
            s.text().contains("RIGHT") && !s.text().contains("WRONG"),
            "{}",
            s.text()
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Issue 32: a chain of 16,000 imports overflowed the stack (the walk
    /// recursed), and 16,000 imports of one file took seconds (a Vec of
    /// seen files, the joined text's lines counted again per file).
    #[test]
    fn long_chains_and_wide_imports_load_in_linear_time() {
        let d = std::env::temp_dir().join(format!("rpl-chain-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        const N: usize = 16_000;
        for i in 0..N {
            let next = if i + 1 < N {
                format!("import \"c{}.rpl\";\n", i + 1)
            } else {
                String::new()
            };
            std::fs::write(
                d.join(format!("c{i}.rpl")),
                format!("{next}const C{i}: int = {i};\n"),
            )
            .unwrap();
        }
        let t = std::time::Instant::now();
        let (s, diags) = Sources::load(&d.join("c0.rpl")).unwrap();
        assert!(diags.is_empty(), "{diags:?}");
        assert_eq!(s.files().len(), N);
        assert_eq!(s.main_name(), d.join("c0.rpl").display().to_string());
        // The deepest file comes first; lines count across the join.
        assert!(s.files()[0].name.ends_with(&format!("c{}.rpl", N - 1)));
        // c15999 has one line, the others two each.
        assert_eq!(s.files()[N - 1].first_line as usize, 1 + 1 + 2 * (N - 2));
        let wide: String = (0..N).map(|i| format!("import \"c{i}.rpl\";\n")).collect();
        std::fs::write(d.join("wide.rpl"), wide).unwrap();
        let (s, _) = Sources::load(&d.join("wide.rpl")).unwrap();
        assert_eq!(s.files().len(), N + 1, "each file once");
        assert!(
            t.elapsed() < std::time::Duration::from_secs(20),
            "{:?}",
            t.elapsed()
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn spans_map_back_to_their_file() {
        let mut s = Sources::single("a.rpl", "var x: int = 1;");
        s.push("b.rpl", "var y: int = 2;\nvar z: int = 3;");
        let at = s.text().find("var z").unwrap();
        let (file, range) = s.local(Span::new(at, at + 5));
        assert_eq!(s.files()[file].name, "b.rpl");
        assert_eq!(&s.file_text(file)[range], "var z");
        assert_eq!(s.files()[1].first_line, 2);
        assert_eq!(s.main_name(), "b.rpl");
    }

    #[test]
    fn imports_come_from_tokens_not_text() {
        let found = imports(
            "// import \"no.rpl\";\nimport \"yes.rpl\";\nvar s: string = \"import \\\"x\\\"\";",
        );
        let paths: Vec<&str> = found.iter().map(|(p, _)| p.as_str()).collect();
        assert_eq!(paths, ["yes.rpl"]);
    }
}
