//! The debug information: line tables and locals. Nothing that runs reads
//! it (a wrong entry cannot change what a program does); it is checked so
//! that a debugger and a fault message can index with it without checks of
//! their own.
#[allow(unused_imports)]
use crate::prelude::*;

use super::{err, tables::type_ok, Rule, VerifyError};
use rpl_bytecode::module::{Func, Module};
use rpl_bytecode::Type;

/// Checks `f`'s line table and locals (rule `DebugInfo`).
pub(super) fn check_debug(m: &Module, fi: u32, f: &Func) -> Result<(), VerifyError> {
    let at = |pc: Option<u32>, detail: String| err(Rule::DebugInfo, Some(fi), pc, detail);
    let len = f.code.len() as u64;
    // A table, if there is one, gives every instruction a line: it starts
    // at pc 0 and its starts rise inside the code.
    if let Some(&(first, _)) = f.lines.first() {
        if first != 0 {
            return Err(at(Some(first), "the line table starts past pc 0".into()));
        }
    }
    for w in f.lines.windows(2) {
        if w[1].0 <= w[0].0 {
            return Err(at(Some(w[1].0), "line table entries out of order".into()));
        }
    }
    // Line 0 is code of no line of its own (a body's implicit return,
    // before its first statement): a debugger steps over it.
    for &(pc, _) in &f.lines {
        if u64::from(pc) >= len {
            return Err(at(Some(pc), "a line table entry past the code".into()));
        }
    }
    for l in &f.locals {
        // A name, or a record local's field held on its own (`p.x`: an
        // unpacked local, spec/bytecode.md).
        let name_ok = l.name.split('.').all(|part| {
            part.chars()
                .next()
                .is_some_and(|c| c.is_alphabetic() || c == '_')
                && part.chars().all(|c| c.is_alphanumeric() || c == '_')
        });
        if !name_ok {
            return Err(at(None, format!("local `{}` is not a name", l.name)));
        }
        if l.reg >= f.regs {
            return Err(at(
                None,
                format!(
                    "local `{}` in r{}, outside the frame of {}",
                    l.name, l.reg, f.regs
                ),
            ));
        }
        if l.from >= l.to || u64::from(l.to) > len {
            return Err(at(
                Some(l.from),
                format!(
                    "local `{}` in scope at {}..{}, not inside the {len} instructions",
                    l.name, l.from, l.to
                ),
            ));
        }
        if l.ty == Type::Unit || !type_ok(&m.types, l.ty) {
            return Err(at(
                None,
                format!("local `{}` has no type of the table", l.name),
            ));
        }
    }
    Ok(())
}
