//! `rpl build` and `rpl disasm`.

use super::check::{read_source, stderr_color, ReadError};
use super::{Color, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use codespan_reporting::term::termcolor::{StandardStream, WriteColor};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Compiles `file` and prints its diagnostics; `None` after errors.
pub fn compile_file(file: &Path, color: Color) -> Result<rpl_bytecode::Module, i32> {
    compile_file_with(file, color, true)
}

/// [`compile_file`]; `warnings`: whether to print warnings of a program
/// that compiles (`rpl test` prints only what fails).
pub fn compile_file_with(
    file: &Path,
    color: Color,
    warnings: bool,
) -> Result<rpl_bytecode::Module, i32> {
    let name = file.display().to_string();
    let mut err = StandardStream::stderr(stderr_color(color));
    // The main file's size and encoding first, with their own messages.
    let source = match read_source(file) {
        Ok(s) => s,
        Err(ReadError::Io(e)) => {
            let _ = writeln!(err, "error: cannot read `{name}`: {e}");
            return Err(EXIT_USAGE);
        }
        Err(ReadError::NotUtf8(at)) => {
            let _ = writeln!(
                err,
                "error[E0001]: `{name}` is not UTF-8 text (invalid byte at offset {at})"
            );
            return Err(EXIT_ERRORS);
        }
    };
    let (sources, load_diags) = super::load_sources(file, source);
    match rpl_compiler::compile_sources(&sources, load_diags) {
        Ok(c) => {
            if warnings {
                let _ = sources.render(&c.warnings, &mut err as &mut dyn WriteColor);
            }
            Ok(c.module)
        }
        Err(diags) => {
            let errors = diags.iter().filter(|d| d.is_error()).count();
            let _ = sources.render(&diags, &mut err as &mut dyn WriteColor);
            let _ = writeln!(
                err,
                "error: `{name}` has {errors} error{}",
                if errors == 1 { "" } else { "s" }
            );
            Err(EXIT_ERRORS)
        }
    }
}

/// Reads a module file: decoded and verified.
pub fn load_module(file: &Path) -> Result<rpl_vm::Verified, i32> {
    let name = file.display();
    let bytes = match rpl_compiler::sources::read_bounded(file, super::MAX_INPUT_BYTES) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot read `{name}`: {e}");
            return Err(EXIT_USAGE);
        }
    };
    let module = match rpl_bytecode::decode(&bytes) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: `{name}` is not a valid RPL module: {e}");
            return Err(EXIT_ERRORS);
        }
    };
    rpl_vm::verify(module).map_err(|e| {
        eprintln!("error: `{name}` fails verification: {e}");
        EXIT_ERRORS
    })
}

fn is_module(file: &Path) -> bool {
    file.extension().is_some_and(|x| x == "rplc")
}

pub fn build(file: &Path, output: Option<PathBuf>, strip: bool, color: Color) -> i32 {
    let mut module = match compile_file(file, color) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let out = output.unwrap_or_else(|| file.with_extension("rplc"));
    if super::is_an_input(&out, &[file]) {
        eprintln!(
            "error: `{}` is the program; choose another output",
            out.display()
        );
        return EXIT_USAGE;
    }
    if strip {
        module.strip();
    }
    let bytes = rpl_bytecode::encode(&module);
    match std::fs::write(&out, &bytes) {
        Ok(()) => {
            eprintln!("wrote `{}` ({} bytes)", out.display(), bytes.len());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: cannot write `{}`: {e}", out.display());
            EXIT_USAGE
        }
    }
}

pub fn disasm(file: &Path) -> i32 {
    let module = if is_module(file) {
        match load_module(file) {
            Ok(v) => v.module().clone(),
            Err(code) => return code,
        }
    } else {
        match compile_file(file, Color::Auto) {
            Ok(m) => m,
            Err(code) => return code,
        }
    };
    let mut out = std::io::stdout().lock();
    match out
        .write_all(rpl_bytecode::disasm::disassemble(&module).as_bytes())
        .and_then(|()| out.flush())
    {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: cannot write the listing: {e}");
            EXIT_USAGE
        }
    }
}
