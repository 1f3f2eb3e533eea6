//! One function's code: operands in range, control flow (jumps, tables,
//! terminators), placement and a bounded body's bound.
#[allow(unused_imports)]
use crate::prelude::*;

#[allow(unused_imports)]
use super::*;
use rpl_bytecode::flow;
use rpl_bytecode::instr::{Instr, Operand, Place};

/// Checks one function; returns the instructions its type check walked.
pub(super) fn check_func(m: &Module, fi: u32, f: &Func) -> Result<u64, VerifyError> {
    let regs = f.regs as usize;
    if regs > 256 || regs < f.params.len() || regs == 0 {
        return Err(err(
            Rule::FrameSize,
            Some(fi),
            None,
            format!("{} registers for {} parameters", regs, f.params.len()),
        ));
    }
    if f.code.is_empty() || !f.code[f.code.len() - 1].is_terminator() {
        return Err(err(Rule::FallsOffEnd, Some(fi), None, ""));
    }
    if f.code.len().saturating_mul(regs) > MAX_VERIFY_CELLS {
        return Err(err(
            Rule::TooLarge,
            Some(fi),
            None,
            format!("{} instructions × {regs} registers", f.code.len()),
        ));
    }
    // Ranges and placement, on every instruction, reachable or not.
    for (pc, ins) in f.code.iter().enumerate() {
        let at = |rule, detail: String| err(rule, Some(fi), Some(pc as u32), detail);
        for (name, op) in ins.operands() {
            let (ok, table) = match op {
                Operand::Reg(r) => ((r as usize) < regs, "register"),
                Operand::Const(k) => ((k as usize) < m.consts.len(), "constant"),
                Operand::Func(x) => ((x as usize) < m.funcs.len(), "function"),
                Operand::Native(x) => ((x as usize) < m.natives.len(), "native"),
                Operand::Extern(x) => ((x as usize) < m.externs.len(), "extern"),
                Operand::Event(x) => ((x as usize) < m.events.len(), "event"),
                Operand::Behaviour(x) => ((x as usize) < m.behaviours.len(), "behaviour"),
                Operand::Global(x) => ((x as usize) < m.globals.len(), "global"),
                Operand::Sensor(x) => ((x as usize) < m.sensors.len(), "sensor"),
                Operand::Site(x) => ((x as u32) < m.sites, "site"),
                Operand::Type(x) => ((x as usize) < m.types.len(), "type"),
                Operand::Jump(_)
                | Operand::ShortJump(_)
                | Operand::Imm8(_)
                | Operand::Imm16(_)
                | Operand::Count(_)
                | Operand::Trips(_) => (true, ""),
            };
            if !ok {
                let rule = if table == "register" {
                    Rule::Register
                } else {
                    Rule::Index
                };
                return Err(at(rule, format!("{} operand `{name}` = {op}", ins.name())));
            }
        }
        if let Some(off) = ins.jump_offset() {
            let target = pc as i64 + 1 + off as i64;
            if target < 0 || target >= f.code.len() as i64 {
                return Err(at(Rule::Jump, format!("to {target}")));
            }
        }
        // A `Switch`'s entries are `Jmp`s, checked as every jump is.
        if let Some(Err(e)) = flow::table(&f.code, pc) {
            return Err(at(
                Rule::Jump,
                format!("the Switch's entry at {e} is not a Jmp in the code"),
            ));
        }
        // Argument windows must fit the frame.
        let window = |base: u8, n: usize| base as usize + n.max(1) <= regs;
        let fits = match *ins {
            Instr::Call { f: c, base } => window(base.0, m.funcs[c.0 as usize].params.len()),
            Instr::CallNative { n, base } => window(base.0, m.natives[n.0 as usize].params.len()),
            Instr::CallExtern { x, base } | Instr::CallAsync { x, base } => {
                window(base.0, m.externs[x.0 as usize].params.len())
            }
            // The deadline after the arguments.
            Instr::CallAsyncWithin { x, base } => {
                window(base.0, m.externs[x.0 as usize].params.len().max(1) + 1)
            }
            Instr::Log { base, count } | Instr::ConcatN { base, count, .. } => {
                window(base.0, count.0 as usize)
            }
            Instr::Emit { e, base } | Instr::Fire { e, base } => {
                window(base.0, m.events[e.0 as usize].outputs.len())
            }
            Instr::Join { b, base } | Instr::Restart { b, base } => {
                window(base.0, m.behaviours[b.0 as usize].params.len())
            }
            // The instance after the arguments.
            Instr::JoinAt { b, base } | Instr::RestartAt { b, base } => {
                window(base.0, m.behaviours[b.0 as usize].params.len() + 1)
            }
            _ => true,
        };
        if !fits {
            return Err(at(
                Rule::FrameSize,
                format!("{}: arguments run past the frame", ins.name()),
            ));
        }
        // Where the table lets it appear, then what the module's tables
        // add: a detector fires only its own event, and a sync call is
        // not of an async extern or a variadic native.
        let placed = match ins.place() {
            Place::Any => true,
            Place::Behaviour => f.kind == FuncKind::Behaviour,
            Place::Handler => f.kind == FuncKind::Handler,
            Place::Detector => f.kind == FuncKind::Detector,
            Place::Emitter => !matches!(f.kind, FuncKind::Detector | FuncKind::Plain { .. }),
        };
        let allowed = placed
            && match *ins {
                Instr::Fire { e, .. } => matches!(
                    &m.events[e.0 as usize].source,
                    EventSource::Detector { func, .. } if *func == fi
                ),
                Instr::CallExtern { x, .. } => !m.externs[x.0 as usize].is_async,
                Instr::CallNative { n, .. } => !m.natives[n.0 as usize].variadic,
                _ => true,
            };
        if !allowed {
            return Err(at(
                Rule::Placement,
                format!("{} in a {:?} function", ins.name(), f.kind),
            ));
        }
        // An instance is named only of an instanced behaviour, and a
        // restart of one names its instance.
        let instanced = match *ins {
            Instr::JoinAt { b, .. }
            | Instr::SuspendAt { b, .. }
            | Instr::ResumeAt { b, .. }
            | Instr::QuitAt { b, .. }
            | Instr::RestartAt { b, .. } => Some((b, true)),
            Instr::Restart { b, .. } => Some((b, false)),
            _ => None,
        };
        if let Some((b, wants)) = instanced {
            let def = &m.behaviours[b.0 as usize];
            if (def.instances > 0) != wants {
                return Err(at(
                    Rule::Placement,
                    format!(
                        "{} of ${}, which has {}",
                        ins.name(),
                        def.name,
                        if wants {
                            "no instance bound"
                        } else {
                            "an instance bound (name the instance)"
                        }
                    ),
                ));
            }
        }
    }
    check_types(m, fi, f)
}
