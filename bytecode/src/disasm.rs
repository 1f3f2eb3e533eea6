//! A readable listing of a module, with source names and lines.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::{Instr, Operand};
use crate::module::*;
use core::fmt::Write;

/// The listing of `m`: tables, then every function's code with the source
/// line of each instruction and operands annotated by name.
pub fn disassemble(m: &Module) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "; RPL module `{}`, format version {}",
        m.source_name,
        crate::encode::VERSION
    );
    let tn = |t: crate::Type| crate::type_name(&m.types, t);
    section(
        &mut o,
        "source files",
        m.files
            .iter()
            .map(|(name, line)| format!("from L{line:<5} {name}")),
    );
    section(
        &mut o,
        "types",
        m.types.iter().enumerate().map(|(i, d)| match d {
            crate::TypeDef::Record { name, fields } => {
                let fs: Vec<String> = fields
                    .iter()
                    .map(|(f, t)| format!("{f}: {}", tn(*t)))
                    .collect();
                format!("t{i:<4} type {name} = {{ {} }}", fs.join(", "))
            }
            crate::TypeDef::List { elem, cap } => format!("t{i:<4} [{}; {cap}]", tn(*elem)),
            crate::TypeDef::Map { pair, cap } => format!("t{i:<4} map t{pair}; {cap}"),
            crate::TypeDef::Enum { name, variants } => {
                format!("t{i:<4} enum {name} {{ {} }}", variants.join(", "))
            }
        }),
    );
    section(
        &mut o,
        "constants",
        m.consts
            .iter()
            .enumerate()
            .map(|(i, c)| format!("k{i:<4} {}", konst(c))),
    );
    section(
        &mut o,
        "sensors",
        m.sensors
            .iter()
            .enumerate()
            .map(|(i, s)| format!("s{i:<4} {}: {}", s.name, tn(s.ty))),
    );
    section(
        &mut o,
        "externs",
        m.externs.iter().enumerate().map(|(i, x)| {
            let ps: Vec<String> = x.params.iter().map(|t| tn(*t)).collect();
            format!(
                "x{i:<4} {}fn {}({}) -> {}",
                if x.is_async { "async " } else { "" },
                x.name,
                ps.join(", "),
                tn(x.ret)
            )
        }),
    );
    section(
        &mut o,
        "natives",
        m.natives.iter().enumerate().map(|(i, n)| {
            let ps: Vec<&str> = n.params.iter().map(|t| t.name()).collect();
            let ps = if n.variadic {
                "...".to_owned()
            } else {
                ps.join(", ")
            };
            format!("n{i:<4} {}({ps}) -> {}", n.name, n.ret)
        }),
    );
    section(
        &mut o,
        "resources",
        m.resources
            .iter()
            .enumerate()
            .map(|(i, r)| format!("r{i:<4} {r}")),
    );
    section(
        &mut o,
        "globals",
        m.globals
            .iter()
            .enumerate()
            .map(|(i, g)| format!("g{i:<4} {}: {} = {}", g.name, tn(g.ty), konst(&g.init))),
    );
    section(
        &mut o,
        "events",
        m.events.iter().enumerate().map(|(i, e)| {
            let outs: Vec<String> = e
                .outputs
                .iter()
                .map(|(n, t)| format!("{n}: {}", tn(*t)))
                .collect();
            let src = match &e.source {
                EventSource::Detector { func, inputs } => {
                    let ins: Vec<&str> = inputs
                        .iter()
                        .map(|&s| name(&m.sensors, s, |x| &x.name))
                        .collect();
                    format!("detector fn{func} on [{}]", ins.join(", "))
                }
                EventSource::Every { period_us } => format!("every {}", duration(*period_us)),
                EventSource::EveryFrom { period_us, from_us } => {
                    format!("every {} from {}", duration(*period_us), clock(*from_us))
                }
                EventSource::At { time_us } => format!("at {}", clock(*time_us)),
                EventSource::None => "raised".to_owned(),
            };
            format!("@{i:<4} {}({}) {src}", e.name, outs.join(", "))
        }),
    );
    section(
        &mut o,
        "behaviours",
        m.behaviours.iter().enumerate().map(|(i, b)| {
            let uses: Vec<&str> = b
                .uses
                .iter()
                .map(|&r| name(&m.resources, r, |x| x))
                .collect();
            let hooks = [
                ("suspend", b.hooks.on_suspend),
                ("resume", b.hooks.on_resume),
                ("quit", b.hooks.on_quit),
            ]
            .iter()
            .filter_map(|(n, f)| f.map(|f| format!(" on {n} fn{f}")))
            .collect::<String>();
            let ps: Vec<String> = b
                .params
                .iter()
                .map(|(n, t)| format!("{n}: {}", tn(*t)))
                .collect();
            let bound = if b.instances > 0 {
                format!("[{}]", b.instances)
            } else {
                String::new()
            };
            format!(
                "${i:<4} {}{bound}({}) uses [{}] body fn{}{hooks}",
                b.name,
                ps.join(", "),
                uses.join(", "),
                b.body
            )
        }),
    );
    if m.sites > 0 {
        section(
            &mut o,
            "when sites",
            core::iter::once(format!("{}", m.sites)),
        );
    }
    section(
        &mut o,
        "rules",
        m.rules.iter().enumerate().map(|(i, r)| {
            let mut s = format!("#{i:<4} level {}", r.level);
            if !r.preempts.is_empty() {
                let _ = write!(s, " preempts {:?}", r.preempts);
            }
            if r.parallel != 1 {
                let _ = write!(s, " parallel {}", r.parallel);
            }
            match r.overflow {
                crate::module::Overflow::Drop => {}
                crate::module::Overflow::Queue(n) => {
                    let _ = write!(s, " queue {n}");
                }
                crate::module::Overflow::Latest => s.push_str(" latest"),
            }
            for (j, h) in r.handlers.iter().enumerate() {
                let depth = ancestors(r, j);
                let _ = write!(
                    s,
                    "\n        {}[{j}] @{} fn{}",
                    "  ".repeat(depth),
                    name(&m.events, h.event, |e| &e.name),
                    h.func
                );
                if let Some(p) = h.parent {
                    let _ = write!(s, " in [{p}]");
                }
            }
            s
        }),
    );
    for (i, f) in m.funcs.iter().enumerate() {
        let ps: Vec<String> = f.params.iter().map(|t| tn(*t)).collect();
        let bound = if f.kind.is_bounded() || f.bound != 0 {
            format!(", bound {}", f.bound)
        } else {
            String::new()
        };
        let _ = writeln!(
            o,
            "\nfn{i} `{}` ({:?}) ({}) -> {}, {} registers{bound}",
            f.name,
            f.kind,
            ps.join(", "),
            tn(f.ret),
            f.regs
        );
        for l in &f.locals {
            let _ = writeln!(
                o,
                "  local r{} `{}` {} {:04}..{:04}",
                l.reg,
                l.name,
                tn(l.ty),
                l.from,
                l.to
            );
        }
        let mut last_line = None;
        for (pc, ins) in f.code.iter().enumerate() {
            let line = f.line_at(pc);
            let shown = if line != last_line {
                line.map_or(String::new(), |l| format!("L{l}"))
            } else {
                String::new()
            };
            last_line = line;
            let _ = writeln!(
                o,
                "  {pc:04}  {shown:<6} {:<11} {}",
                ins.name(),
                operands(m, ins, pc)
            );
        }
    }
    o
}

/// A duration as the source writes it.
fn duration(us: i64) -> String {
    let mut s = String::new();
    let _ = crate::duration::write(us, &mut s);
    s
}

/// A time of day: `09:00`, with seconds and microseconds where it has them.
fn clock(us: i64) -> String {
    let (h, m, s, frac) = (
        us / 3_600_000_000,
        us / 60_000_000 % 60,
        us / 1_000_000 % 60,
        us % 1_000_000,
    );
    match (s, frac) {
        (0, 0) => format!("{h:02}:{m:02}"),
        (s, 0) => format!("{h:02}:{m:02}:{s:02}"),
        (s, f) => format!("{h:02}:{m:02}:{s:02}.{f:06}"),
    }
}

fn ancestors(r: &RuleDef, mut j: usize) -> usize {
    let mut d = 0;
    while let Some(p) = r.handlers.get(j).and_then(|h| h.parent) {
        d += 1;
        j = p as usize;
        if d > r.handlers.len() {
            break;
        }
    }
    d
}

fn section(o: &mut String, title: &str, rows: impl Iterator<Item = String>) {
    let rows: Vec<String> = rows.collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(o, "\n; {title}");
    for r in rows {
        let _ = writeln!(o, "  {r}");
    }
}

fn konst(c: &Const) -> String {
    match c {
        Const::Int(i) => format!("int {i}"),
        Const::Float(x) => format!("float {x:?}"),
        Const::Str(s) => format!("string {s:?}"),
        Const::Agg(t, items) => {
            let items: Vec<String> = items.iter().map(konst).collect();
            format!("t{t} [{}]", items.join(", "))
        }
    }
}

fn name<'a, T>(table: &'a [T], i: u32, f: impl Fn(&'a T) -> &'a str) -> &'a str {
    table.get(i as usize).map_or("?", f)
}

fn operands(m: &Module, ins: &Instr, pc: usize) -> String {
    let parts: Vec<String> = ins
        .operands()
        .into_iter()
        .map(|(_, op)| match op {
            Operand::Const(k) => match m.consts.get(k as usize) {
                Some(c) => format!("k{k} ({})", konst(c)),
                None => format!("k{k}"),
            },
            Operand::Func(f) => format!("fn{f} <{}>", name(&m.funcs, f as u32, |x| &x.name)),
            Operand::Native(n) => format!("n{n} <{}>", name(&m.natives, n as u32, |x| &x.name)),
            Operand::Extern(x) => format!("x{x} <{}>", name(&m.externs, x as u32, |e| &e.name)),
            Operand::Event(e) => format!("@{}", name(&m.events, e as u32, |x| &x.name)),
            Operand::Behaviour(b) => format!("${}", name(&m.behaviours, b as u32, |x| &x.name)),
            Operand::Global(g) => format!("g{g} <{}>", name(&m.globals, g as u32, |x| &x.name)),
            Operand::Sensor(s) => format!("s{s} <{}>", name(&m.sensors, s as u32, |x| &x.name)),
            Operand::Jump(off) => format!("{off:+} -> {:04}", pc as i64 + 1 + off as i64),
            Operand::Type(t) => match m.types.get(t as usize) {
                Some(d) => format!("t{t} <{}>", crate::type_name(&m.types, d.as_type(t))),
                None => format!("t{t}"),
            },
            Operand::ShortJump(off) => format!("{off:+} -> {:04}", pc as i64 + 1 + off as i64),
            other => other.to_string(),
        })
        .collect();
    parts.join(", ")
}

/// The instruction table as Markdown rows, as `spec/bytecode.md` prints it.
pub fn opcode_table_markdown() -> String {
    use crate::instr::{Place, SigInfo};
    let mut o = String::from(
        "| op | name | operands | reads → writes | where | effect |\n|---|---|---|---|---|---|\n",
    );
    for op in crate::instr::OPS {
        let operands: Vec<String> = op
            .operands
            .iter()
            .map(|(n, k)| format!("{n}:{k:?}"))
            .collect();
        let sig = match op.sig {
            SigInfo::Custom => "from the tables".to_string(),
            SigInfo::Fixed { reads, writes } => {
                let side = |xs: &[(&str, crate::instr::RegKind)]| {
                    let v: Vec<String> = xs.iter().map(|(n, k)| format!("{n}:{k:?}")).collect();
                    if v.is_empty() {
                        "·".to_string()
                    } else {
                        v.join(" ")
                    }
                };
                format!("{} → {}", side(reads), side(writes))
            }
        };
        let mut place = match op.place {
            Place::Any => "any",
            Place::Behaviour => "behaviour",
            Place::Handler => "handler",
            Place::Detector => "detector",
            Place::Emitter => "not detector, plain",
        }
        .to_string();
        if op.term {
            place.push_str(", ends a block");
        }
        if op.block {
            place.push_str(", blocks");
        }
        let _ = writeln!(
            o,
            "| `{:#04x}` | `{}` | {} | {} | {} | {} |",
            op.code,
            op.name,
            operands.join(" "),
            sig,
            place,
            op.effect.replace('|', "\\|")
        );
    }
    o
}
