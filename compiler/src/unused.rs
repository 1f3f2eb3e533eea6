//! Warnings for declarations nothing uses (W0600–W0606), read off the
//! generated module: an instruction that reads a sensor or a global, calls
//! a function or an extern, or joins a behaviour is a use; a behaviour's
//! `uses` uses a resource; a rule's handler handles an event. Code that
//! constant folding removed is no use, which is right: it never runs.

use crate::diagnostic::{Code, Diagnostic};
use crate::sema::Analysis;
use rpl_bytecode::instr::Instr;
use rpl_bytecode::Module;

/// One warning per declaration the program never uses.
pub fn unused(m: &Module, a: &Analysis) -> Vec<Diagnostic> {
    let s = &a.symbols;
    let mut sensors = vec![false; s.sensors.len()];
    let mut externs = vec![false; s.externs.len()];
    let mut globals = vec![false; s.globals.len()];
    let mut called = vec![false; m.funcs.len()];
    let mut joined = vec![false; s.behaviours.len()];
    let mut resources = vec![false; s.resources.len()];
    let mut handled = vec![false; s.events.len()];
    let mark = |v: &mut Vec<bool>, i: usize| {
        if let Some(x) = v.get_mut(i) {
            *x = true;
        }
    };
    for f in &m.funcs {
        for ins in &f.code {
            match *ins {
                Instr::GetSensor { s, .. } => mark(&mut sensors, s.0 as usize),
                Instr::GetGlobal { g, .. } => mark(&mut globals, g.0 as usize),
                Instr::CallExtern { x, .. }
                | Instr::CallAsync { x, .. }
                | Instr::CallAsyncWithin { x, .. } => mark(&mut externs, x.0 as usize),
                Instr::Call { f, .. } => mark(&mut called, f.0 as usize),
                Instr::Join { b, .. } | Instr::Restart { b, .. } => mark(&mut joined, b.0 as usize),
                _ => {}
            }
        }
    }
    for e in &s.events {
        for &i in &e.inputs {
            mark(&mut sensors, i as usize);
        }
    }
    for b in &m.behaviours {
        for &r in &b.uses {
            mark(&mut resources, r as usize);
        }
    }
    for r in &m.rules {
        for h in &r.handlers {
            mark(&mut handled, h.event as usize);
        }
    }
    let mut out = Vec::new();
    let mut warn = |code: Code, span, message: String, help: &str| {
        out.push(Diagnostic::error(code, span, message).with_help(help));
    };
    for (_, x) in s.sensors.iter().enumerate().filter(|(i, _)| !sensors[*i]) {
        warn(
            Code::UnusedSensor,
            x.span,
            format!("sensor `{}` is never read", x.name),
            "read it in a detector, a behaviour or a function, or remove it",
        );
    }
    for (_, x) in s.externs.iter().enumerate().filter(|(i, _)| !externs[*i]) {
        warn(
            Code::UnusedExtern,
            x.span,
            format!("extern `{}` is never called", x.name),
            "the host must still provide it; remove it if the robot does not need it",
        );
    }
    for (i, (name, span)) in s.resources.iter().enumerate() {
        if !resources[i] {
            warn(
                Code::UnusedResource,
                *span,
                format!("no behaviour uses resource `{name}`"),
                "a behaviour claims it with `uses`, after its parameters",
            );
        }
    }
    for (i, g) in s.globals.iter().enumerate() {
        if !globals[i] && !g.is_const {
            warn(
                Code::UnusedGlobal,
                g.span,
                format!("global `{}` is never read", g.name),
                "remove it, or read it where it matters",
            );
        }
    }
    for f in &s.fns {
        let used = m
            .funcs
            .iter()
            .position(|x| x.name == f.name)
            .is_some_and(|i| called[i]);
        if !used {
            warn(
                Code::UnusedFunction,
                f.span,
                format!("function `{}` is never called", f.name),
                "a host can still call it by name (`Instance::call`); otherwise remove it",
            );
        }
    }
    for (i, b) in s.behaviours.iter().enumerate() {
        if !joined[i] {
            warn(
                Code::NeverJoined,
                b.span,
                format!("no rule joins `${}`", b.name),
                "a behaviour runs only when a rule joins it: `#@Event { join $Name; }`",
            );
        }
    }
    for (i, e) in s.events.iter().enumerate() {
        if !handled[i] && !e.builtin {
            warn(
                Code::UnhandledEvent,
                e.span,
                format!("no rule handles `@{}`", e.name),
                "an event only matters to a rule that handles it: `#@Name { … }`",
            );
        }
    }
    out
}
