//! `rpl check FILE...`

use super::{Color, Format, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use codespan_reporting::term::termcolor::{ColorChoice, StandardStream, WriteColor};
use rpl_compiler::sources::Sources;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

/// Colour for diagnostics on stderr: `auto` means a terminal without
/// `NO_COLOR`.
pub fn stderr_color(color: Color) -> ColorChoice {
    match color {
        Color::Always => ColorChoice::Always,
        Color::Never => ColorChoice::Never,
        Color::Auto
            if std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none() =>
        {
            ColorChoice::Auto
        }
        Color::Auto => ColorChoice::Never,
    }
}

pub fn run(
    files: &[PathBuf],
    format: Format,
    color: Color,
    deny_warnings: bool,
    levels: bool,
) -> i32 {
    let mut err = StandardStream::stderr(stderr_color(color));
    let (mut errors, mut warnings, mut unreadable) = (0usize, 0usize, false);
    let mut files_checked = 0usize;
    let mut read_files = std::collections::BTreeSet::new();
    for path in files {
        let name = path.display().to_string();
        // The main file's size and encoding first, with their own messages.
        let source = match read_source(path) {
            Ok(s) => s,
            Err(ReadError::Io(e)) => {
                let _ = writeln!(err, "error: cannot read `{name}`: {e}");
                unreadable = true;
                continue;
            }
            Err(ReadError::NotUtf8(offset)) => {
                let _ = writeln!(
                    err,
                    "error[E0001]: `{name}` is not UTF-8 text (invalid byte at offset {offset})"
                );
                errors += 1;
                continue;
            }
        };
        files_checked += 1;
        let (sources, load_diags) = super::load_sources(path, source);
        // Each file read once, the imported ones too.
        for f in sources.files() {
            read_files.insert(f.name.clone());
        }
        let checked = rpl_compiler::check_sources(&sources, load_diags);
        let diags = &checked.diagnostics;
        if levels {
            print_levels(&checked, &sources);
        }
        let e = diags.iter().filter(|d| d.is_error()).count();
        errors += e;
        warnings += diags.len() - e;
        let _ = match format {
            Format::Human => sources.render(diags, &mut err as &mut dyn WriteColor),
            Format::Short => {
                // One line each, every one of them: tools read this format.
                diags.iter().try_for_each(|d| {
                    let (file, line, col) = sources.place(d.span);
                    let sev = if d.is_error() { "error" } else { "warning" };
                    writeln!(err, "{file}:{line}:{col}: {sev}[{}]: {}", d.code, d.message)
                })
            }
        };
    }
    let failed = errors > 0 || (deny_warnings && warnings > 0);
    // Files that could not be read were not checked: they are not counted,
    // and with none checked there is no summary.
    if files_checked > 0 {
        // The files read, imports included: `3 files checked` for one main
        // file and its two imports.
        let n = read_files.len().max(files_checked);
        let summary = format!(
            "{n} file{} checked: {errors} error{}, {warnings} warning{}",
            s(n),
            s(errors),
            s(warnings)
        );
        let _ = writeln!(err, "{summary}");
    }
    if unreadable {
        EXIT_USAGE
    } else if failed {
        EXIT_ERRORS
    } else {
        EXIT_OK
    }
}

/// `--levels`: each rule's priority level, highest first, with where it
/// is and what it preempts.
fn print_levels(checked: &rpl_compiler::Checked, sources: &Sources) {
    let a = &checked.analysis;
    let mut order: Vec<usize> = (0..a.rules.len()).collect();
    order.sort_by_key(|&r| (std::cmp::Reverse(a.rules[r].level), r));
    for r in order {
        let rule = &a.rules[r];
        let event = a
            .symbols
            .events
            .get(rule.event as usize)
            .map_or("?", |e| e.name.as_str());
        let (file, line, _) = sources.place(rule.span);
        let preempts: Vec<String> = rule
            .preempts
            .iter()
            .filter_map(|&p| a.rules.get(p as usize))
            .filter_map(|p| a.symbols.events.get(p.event as usize))
            .map(|e| format!("@{}", e.name))
            .collect();
        println!(
            "level {:>3}  rule #{r} @{event}  {file}:{line}{}",
            rule.level,
            if preempts.is_empty() {
                String::new()
            } else {
                format!("  preempts {}", preempts.join(", "))
            }
        );
    }
}

fn s(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

pub enum ReadError {
    Io(std::io::Error),
    /// Offset of the first byte that is not UTF-8.
    NotUtf8(usize),
}

/// Reads a source file as UTF-8 text.
pub fn read_source(path: &Path) -> Result<String, ReadError> {
    // The front end's limit holds while reading (a device reports size 0).
    let limit = rpl_compiler::parser::MAX_SOURCE_BYTES as u64;
    let bytes = rpl_compiler::sources::read_bounded(path, limit).map_err(ReadError::Io)?;
    String::from_utf8(bytes).map_err(|e| ReadError::NotUtf8(e.utf8_error().valid_up_to()))
}
