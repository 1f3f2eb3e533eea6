//! Compile errors as values: `rpl_check` gives every diagnostic of a
//! source (code, severity, file, line, column, message, help) beside the
//! text `rpl check` renders, so that a C host can show them its own way.

use crate::config::set_last;
use crate::{guard, text, write_c, RplStatus};
#[cfg(feature = "compiler")]
use rpl::compiler::sources::Sources;
use std::ffi::{c_char, CString};

/// One diagnostic, as `rpl_diagnostics_get` gives it. Every string is
/// NUL-terminated UTF-8 owned by the `RplDiagnostics` it came from, valid
/// until `rpl_diagnostics_free`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RplDiagnostic {
    /// Its stable code, `"E0200"` (`spec/diagnostics.md`).
    pub code: *const c_char,
    /// 1 for an error (the program does not compile), 0 for a warning.
    pub is_error: i32,
    /// The file it is in, as named to `rpl_check`.
    pub file: *const c_char,
    /// 1-based line.
    pub line: u32,
    /// 1-based column, in characters.
    pub column: u32,
    /// What is wrong, in one sentence.
    pub message: *const c_char,
    /// How to fix it, or null.
    pub help: *const c_char,
}

/// One diagnostic's strings, kept for the pointers handed out.
struct Owned {
    code: CString,
    is_error: bool,
    file: CString,
    line: u32,
    column: u32,
    message: CString,
    help: Option<CString>,
}

/// The diagnostics of one source: made by `rpl_check`, read with
/// `rpl_diagnostics_count`, `rpl_diagnostics_get` and
/// `rpl_diagnostics_render`, freed with `rpl_diagnostics_free`.
pub struct RplDiagnostics {
    items: Vec<Owned>,
    errors: usize,
    rendered: String,
}

#[cfg(feature = "compiler")]
fn c(s: &str) -> CString {
    CString::new(s.replace('\0', "")).unwrap_or_default()
}

/// Checks `source` (named `name` in messages) and gives its diagnostics,
/// errors and warnings, in source order; null only for a null or
/// non-UTF-8 argument, or in a library built without the compiler (the
/// message in `rpl_last_error`). A source that
/// compiles has no errors (`rpl_diagnostics_errors` is 0).
///
/// # Safety
/// `source` and `name` are null or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn rpl_check(
    source: *const c_char,
    name: *const c_char,
) -> *mut RplDiagnostics {
    let mut out = std::ptr::null_mut();
    guard(|| {
        // SAFETY: null or NUL-terminated, by the contract.
        let (Some(src), Some(name)) = (unsafe { text(source) }, unsafe { text(name) }) else {
            set_last("a null pointer or a string that is not UTF-8");
            return RplStatus::BadArgument;
        };
        let Some((items, rendered)) = check(src, name) else {
            return RplStatus::Compile;
        };
        let errors = items.iter().filter(|d| d.is_error).count();
        out = Box::into_raw(Box::new(RplDiagnostics {
            items,
            errors,
            rendered,
        }));
        RplStatus::Ok
    });
    out
}

/// The diagnostics of `src` and their rendered text.
#[cfg(feature = "compiler")]
fn check(src: &str, name: &str) -> Option<(Vec<Owned>, String)> {
    let sources = Sources::single(name, src);
    let checked = rpl::compiler::check_sources(&sources, Vec::new());
    let mut rendered = Vec::new();
    let _ = sources.render(
        &checked.diagnostics,
        &mut codespan_reporting::term::termcolor::NoColor::new(&mut rendered),
    );
    let items = checked
        .diagnostics
        .iter()
        .map(|d| {
            let (file, line, column) = sources.place(d.span);
            Owned {
                code: c(d.code.as_str()),
                is_error: d.is_error(),
                file: c(&file),
                line: u32::try_from(line).unwrap_or(u32::MAX),
                column: u32::try_from(column).unwrap_or(u32::MAX),
                message: c(&d.message),
                help: d.help.as_deref().map(c),
            }
        })
        .collect();
    Some((items, String::from_utf8_lossy(&rendered).into_owned()))
}

/// A bytecode-only build has no compiler to check with: `rpl_check`
/// gives null, saying so in `rpl_last_error`.
#[cfg(not(feature = "compiler"))]
fn check(_: &str, _: &str) -> Option<(Vec<Owned>, String)> {
    set_last(crate::NO_COMPILER);
    None
}

/// How many diagnostics there are (0 for null).
///
/// # Safety
/// `d` is null or live.
#[no_mangle]
pub unsafe extern "C" fn rpl_diagnostics_count(d: *const RplDiagnostics) -> usize {
    // SAFETY: null or live, by the contract.
    unsafe { d.as_ref() }.map_or(0, |d| d.items.len())
}

/// How many of them are errors (0 for null).
///
/// # Safety
/// `d` is null or live.
#[no_mangle]
pub unsafe extern "C" fn rpl_diagnostics_errors(d: *const RplDiagnostics) -> usize {
    // SAFETY: null or live, by the contract.
    unsafe { d.as_ref() }.map_or(0, |d| d.errors)
}

/// Diagnostic `i`, into `*out`; its strings belong to `d`.
///
/// # Safety
/// `d` is null or live; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn rpl_diagnostics_get(
    d: *const RplDiagnostics,
    i: usize,
    out: *mut RplDiagnostic,
) -> RplStatus {
    guard(|| {
        // SAFETY: null or live, by the contract.
        let Some(x) = (unsafe { d.as_ref() }).and_then(|d| d.items.get(i)) else {
            return RplStatus::BadArgument;
        };
        if out.is_null() {
            return RplStatus::BadArgument;
        }
        // SAFETY: checked non-null; writable by the contract. The pointers
        // are into `d`'s strings, which live until it is freed.
        unsafe {
            *out = RplDiagnostic {
                code: x.code.as_ptr(),
                is_error: i32::from(x.is_error),
                file: x.file.as_ptr(),
                line: x.line,
                column: x.column,
                message: x.message.as_ptr(),
                help: x.help.as_ref().map_or(std::ptr::null(), |h| h.as_ptr()),
            }
        };
        RplStatus::Ok
    })
}

/// Every diagnostic rendered as `rpl check` prints it (the source line,
/// a caret, help and notes), into `buf`, truncated and NUL-terminated;
/// returns the bytes the whole text needs with its NUL (`len` 0 asks).
///
/// # Safety
/// `d` is null or live; `buf` is null or `len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn rpl_diagnostics_render(
    d: *const RplDiagnostics,
    buf: *mut c_char,
    len: usize,
) -> usize {
    // SAFETY: null or live, by the contract.
    let Some(d) = (unsafe { d.as_ref() }) else {
        return 0;
    };
    write_c(&d.rendered, buf, len);
    d.rendered.len() + 1
}

/// Frees diagnostics (and every string `rpl_diagnostics_get` handed out).
///
/// # Safety
/// `d` is null or came from `rpl_check` and was not freed.
#[no_mangle]
pub unsafe extern "C" fn rpl_diagnostics_free(d: *mut RplDiagnostics) {
    if !d.is_null() {
        // SAFETY: a live box, by the contract.
        drop(unsafe { Box::from_raw(d) });
    }
}
