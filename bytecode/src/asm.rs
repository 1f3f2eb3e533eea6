//! The assembler: the inverse of [`crate::disasm`]. It reads a listing as
//! `rpl disasm` writes it and builds the module, so that tests of the VM
//! and the verifier are text (`.rplasm` files) rather than hand-built
//! tables, and a listing can be edited and run.
//!
//! The numbers are what counts: `k3`, `fn2`, `n0`, `x1`, `g2`, `s0`, `t1`,
//! `w0`, `+4`. What the listing adds for the reader is skipped: a
//! constant's value in `(…)`, a name in `<…>`, a jump's target after `->`,
//! the pc column. Events and behaviours are written by name (`@Start`,
//! `$Patrol`, the first entry of that name) or by number (`@1`, `$0`).
//! A row names its own index (`k0`, `@1`, `fn2`); a later row with the
//! same index replaces the earlier one, so a test can take a shared
//! listing and change one entry. Every line that is not a section title, a
//! row or an instruction is a comment if it starts with `;`, and an error
//! otherwise, with its line number.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::{Instr, OperandKind, OPS};
use crate::module::*;
use crate::{Type, TypeDef};
use core::fmt;

/// Why a listing did not assemble, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AsmError {
    /// The line, from 1.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for AsmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl core::error::Error for AsmError {}

type R<T> = Result<T, String>;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    None,
    Files,
    Types,
    Consts,
    Sensors,
    Externs,
    Natives,
    Resources,
    Globals,
    Events,
    Behaviours,
    Sites,
    Rules,
}

const SECTIONS: [(&str, Section); 12] = [
    ("source files", Section::Files),
    ("types", Section::Types),
    ("constants", Section::Consts),
    ("sensors", Section::Sensors),
    ("externs", Section::Externs),
    ("natives", Section::Natives),
    ("resources", Section::Resources),
    ("globals", Section::Globals),
    ("events", Section::Events),
    ("behaviours", Section::Behaviours),
    ("when sites", Section::Sites),
    ("rules", Section::Rules),
];

/// Rows by index, in the order they may arrive; gaps are an error at the
/// end.
struct Table<T>(Vec<Option<T>>);

impl<T> Table<T> {
    fn put(&mut self, i: usize, v: T) -> R<()> {
        if i > u16::MAX as usize {
            return Err(format!("index {i} is past the largest table"));
        }
        if self.0.len() <= i {
            self.0.resize_with(i + 1, || None);
        }
        self.0[i] = Some(v);
        Ok(())
    }
    fn done(self, what: &str) -> R<Vec<T>> {
        let mut out = Vec::with_capacity(self.0.len());
        for (i, v) in self.0.into_iter().enumerate() {
            out.push(v.ok_or_else(|| format!("{what} {i} is missing"))?);
        }
        Ok(out)
    }
}

/// Where a function's code lines go while the listing is read.
struct FuncRows {
    func: Func,
    next_pc: usize,
    last_line: Option<u32>,
}

/// Assembles a listing into a module. The module is not verified: that is
/// the verifier's job, and tests hand it broken modules on purpose.
///
/// # Errors
///
/// The first line that does not read, with what was expected.
pub fn assemble(text: &str) -> Result<Module, AsmError> {
    let mut a = Asm::default();
    let mut section = Section::None;
    let mut rule: Option<usize> = None;
    let mut func: Option<usize> = None;
    for (n, raw) in text.lines().enumerate() {
        let at = |message: String| AsmError {
            line: n + 1,
            message,
        };
        let line = raw.trim_end();
        let body = line.trim_start();
        if body.is_empty() {
            continue;
        }
        if let Some(rest) = body.strip_prefix(';') {
            let rest = rest.trim();
            if let Some(name) = rest
                .strip_prefix("RPL module `")
                .and_then(|r| r.split_once('`'))
            {
                a.module.source_name = name.0.to_string();
            } else if let Some(&(_, s)) = SECTIONS.iter().find(|(t, _)| *t == rest) {
                section = s;
                func = None;
                rule = None;
            }
            continue;
        }
        // A function header (`fn2 …`): code lines start with their pc.
        let header = body
            .strip_prefix("fn")
            .filter(|r| r.starts_with(|c: char| c.is_ascii_digit()));
        let r = if let Some(rest) = header {
            section = Section::None;
            rule = None;
            a.func_header(rest).map(|i| func = Some(i))
        } else if let (Some(i), Some(rest)) = (func, body.strip_prefix("local ")) {
            a.local(i, rest)
        } else if let Some(i) = func {
            a.code_line(i, body)
        } else if section == Section::Rules && body.starts_with('[') {
            match rule {
                Some(ri) => a.handler(ri, body),
                None => Err("a handler row before its rule".into()),
            }
        } else {
            a.row(section, body).map(|ri| {
                if section == Section::Rules {
                    rule = ri;
                }
            })
        };
        r.map_err(at)?;
    }
    a.finish().map_err(|message| AsmError {
        line: text.lines().count(),
        message,
    })
}

#[derive(Default)]
struct Asm {
    module: Module,
    types: Vec<Option<TypeDef>>,
    consts: Vec<Option<Const>>,
    sensors: Vec<Option<SensorDef>>,
    externs: Vec<Option<ExternDef>>,
    natives: Vec<Option<NativeImport>>,
    resources: Vec<Option<String>>,
    globals: Vec<Option<GlobalDef>>,
    events: Vec<Option<EventDef>>,
    behaviours: Vec<Option<BehaviourDef>>,
    rules: Vec<Option<RuleDef>>,
    funcs: Vec<Option<FuncRows>>,
}

/// Splits `prefix` + a number off the front of a row: `k12 …` → (12, "…").
fn index<'a>(row: &'a str, prefix: &str) -> R<(usize, &'a str)> {
    let rest = row
        .strip_prefix(prefix)
        .ok_or_else(|| format!("expected a row `{prefix}N …`, found `{row}`"))?;
    let end = rest
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(rest.len());
    let i = rest[..end]
        .parse::<usize>()
        .map_err(|_| format!("expected a number after `{prefix}` in `{row}`"))?;
    Ok((i, rest[end..].trim_start()))
}

fn put<T>(v: &mut Vec<Option<T>>, i: usize, x: T) -> R<()> {
    let mut t = Table(core::mem::take(v));
    let r = t.put(i, x);
    *v = t.0;
    r
}

fn done<T>(v: Vec<Option<T>>, what: &str) -> R<Vec<T>> {
    Table(v).done(what)
}

impl Asm {
    fn row(&mut self, section: Section, row: &str) -> R<Option<usize>> {
        match section {
            Section::None => return Err(format!("`{row}` is outside any section")),
            Section::Files => {
                let rest = row
                    .strip_prefix("from L")
                    .ok_or("expected `from L<line> <file>`")?;
                let (line, name) = rest.split_once(' ').ok_or("expected a file name")?;
                let line = line.parse().map_err(|_| "a bad line number")?;
                self.module.files.push((name.trim().to_string(), line));
            }
            Section::Types => {
                let (i, rest) = index(row, "t")?;
                let def = self.type_def(rest)?;
                put(&mut self.types, i, def)?;
            }
            Section::Consts => {
                let (i, rest) = index(row, "k")?;
                let mut p = Parser::new(rest);
                let c = p.konst()?;
                p.end()?;
                put(&mut self.consts, i, c)?;
            }
            Section::Sensors => {
                let (i, rest) = index(row, "s")?;
                let (name, ty) = rest.split_once(':').ok_or("expected `name: type`")?;
                let ty = self.ty(ty.trim())?;
                put(
                    &mut self.sensors,
                    i,
                    SensorDef {
                        name: name.trim().to_string(),
                        ty,
                    },
                )?;
            }
            Section::Externs => {
                let (i, rest) = index(row, "x")?;
                let (is_async, rest) = match rest.strip_prefix("async ") {
                    Some(r) => (true, r),
                    None => (false, rest),
                };
                let rest = rest.strip_prefix("fn ").ok_or("expected `fn`")?;
                let (name, params, ret) = self.signature(rest)?;
                put(
                    &mut self.externs,
                    i,
                    ExternDef {
                        name,
                        params,
                        ret,
                        is_async,
                    },
                )?;
            }
            Section::Natives => {
                let (i, rest) = index(row, "n")?;
                let variadic = rest.contains("(...)");
                let text = rest.replace("(...)", "()");
                let (name, params, ret) = self.signature(&text)?;
                put(
                    &mut self.natives,
                    i,
                    NativeImport {
                        name,
                        params,
                        ret,
                        variadic,
                    },
                )?;
            }
            Section::Resources => {
                let (i, rest) = index(row, "r")?;
                put(&mut self.resources, i, rest.to_string())?;
            }
            Section::Globals => {
                let (i, rest) = index(row, "g")?;
                let (name, rest) = rest
                    .split_once(':')
                    .ok_or("expected `name: type = value`")?;
                let (ty, init) = rest.split_once(" = ").ok_or("expected `= value`")?;
                let ty = self.ty(ty.trim())?;
                let mut p = Parser::new(init);
                let init = p.konst()?;
                p.end()?;
                put(
                    &mut self.globals,
                    i,
                    GlobalDef {
                        name: name.trim().to_string(),
                        ty,
                        init,
                    },
                )?;
            }
            Section::Events => {
                let (i, rest) = index(row, "@")?;
                let (name, rest) = rest.split_once('(').ok_or("expected `Name(…)`")?;
                let (outs, source) = rest.split_once(')').ok_or("expected `)`")?;
                let outputs = self.fields(outs)?;
                let source = self.source(source.trim())?;
                put(
                    &mut self.events,
                    i,
                    EventDef {
                        name: name.trim().to_string(),
                        outputs,
                        source,
                    },
                )?;
            }
            Section::Behaviours => {
                let (i, rest) = index(row, "$")?;
                let (name, rest) = rest.split_once('(').ok_or("expected `Name(…)`")?;
                let (params, rest) = rest.split_once(')').ok_or("expected `)`")?;
                let params = self.fields(params)?;
                let rest = rest
                    .trim()
                    .strip_prefix("uses [")
                    .ok_or("expected `uses [`")?;
                let (uses, rest) = rest.split_once(']').ok_or("expected `]`")?;
                let uses = list(uses)
                    .map(|r| self.resource(r))
                    .collect::<R<Vec<u32>>>()?;
                let mut words = rest.split_whitespace();
                if words.next() != Some("body") {
                    return Err("expected `body fnN`".into());
                }
                let body = func_ref(words.next().unwrap_or(""))?;
                let mut hooks = Hooks::default();
                while let Some(w) = words.next() {
                    if w != "on" {
                        return Err(format!(
                            "expected `on suspend|resume|quit fnN`, found `{w}`"
                        ));
                    }
                    let which = words.next().unwrap_or("");
                    let f = Some(func_ref(words.next().unwrap_or(""))?);
                    match which {
                        "suspend" => hooks.on_suspend = f,
                        "resume" => hooks.on_resume = f,
                        "quit" => hooks.on_quit = f,
                        _ => return Err(format!("no hook `on {which}`")),
                    }
                }
                // `Name[n]`: an instanced behaviour.
                let (name, instances) = match name.trim().split_once('[') {
                    Some((n, k)) => {
                        let k = k.strip_suffix(']').ok_or("expected `Name[n]`")?;
                        let k: u16 = k
                            .parse()
                            .map_err(|_| format!("a bad instance bound `{k}`"))?;
                        (n, k)
                    }
                    None => (name.trim(), 0),
                };
                put(
                    &mut self.behaviours,
                    i,
                    BehaviourDef {
                        name: name.to_string(),
                        params,
                        uses,
                        body,
                        hooks,
                        instances,
                    },
                )?;
            }
            Section::Sites => {
                self.module.sites = row.parse().map_err(|_| "expected a count of sites")?;
            }
            Section::Rules => {
                let (i, rest) = index(row, "#")?;
                let rest = rest.strip_prefix("level ").ok_or("expected `level N`")?;
                let (level, rest) = match rest.split_once(' ') {
                    Some((l, r)) => (l, r.trim()),
                    None => (rest, ""),
                };
                let level = level.parse().map_err(|_| "a bad level")?;
                let (preempts, rest) = match rest.strip_prefix("preempts [") {
                    Some(r) => {
                        let (r, rest) = r.split_once(']').ok_or("expected `]`")?;
                        let p = list(r)
                            .map(|x| x.parse::<u32>().map_err(|_| format!("a bad rule `{x}`")))
                            .collect::<R<Vec<u32>>>()?;
                        (p, rest.trim())
                    }
                    None => (Vec::new(), rest),
                };
                // Then `parallel N`, and `queue N` or `latest`, in any order.
                let (mut parallel, mut overflow) = (1u16, Overflow::Drop);
                let mut words = rest.split_whitespace();
                while let Some(w) = words.next() {
                    let mut count = |what: &str| -> R<u16> {
                        let n = words.next().unwrap_or("");
                        n.parse().map_err(|_| format!("a bad {what} `{n}`"))
                    };
                    match w {
                        "parallel" => parallel = count("parallel")?,
                        "queue" => overflow = Overflow::Queue(count("queue")?),
                        "latest" => overflow = Overflow::Latest,
                        _ => return Err(format!("unexpected `{w}`")),
                    }
                }
                put(
                    &mut self.rules,
                    i,
                    RuleDef {
                        level,
                        preempts,
                        handlers: Vec::new(),
                        parallel,
                        overflow,
                    },
                )?;
                return Ok(Some(i));
            }
        }
        Ok(None)
    }

    /// `[j] @Event fnN` or `[j] @Event fnN in [p]`.
    fn handler(&mut self, rule: usize, row: &str) -> R<()> {
        let rest = row.strip_prefix('[').ok_or("expected `[j]`")?;
        let (j, rest) = rest.split_once(']').ok_or("expected `]`")?;
        let j: usize = j.parse().map_err(|_| "a bad handler index")?;
        let mut words = rest.split_whitespace();
        let event = self.event(words.next().unwrap_or(""))?;
        let func = func_ref(words.next().unwrap_or(""))?;
        let parent = match words.next() {
            None => None,
            Some("in") => {
                let p = words.next().unwrap_or("");
                let p = p.trim_start_matches('[').trim_end_matches(']');
                Some(p.parse().map_err(|_| format!("a bad parent `{p}`"))?)
            }
            Some(w) => return Err(format!("unexpected `{w}`")),
        };
        let r = self
            .rules
            .get_mut(rule)
            .and_then(Option::as_mut)
            .ok_or("a handler of a missing rule")?;
        if j != r.handlers.len() {
            return Err(format!(
                "handler [{j}] out of order (expected [{}])",
                r.handlers.len()
            ));
        }
        r.handlers.push(HandlerDef {
            event,
            parent,
            func,
        });
        Ok(())
    }

    /// `` `name` (Kind) (types) -> type, N registers[, bound B] ``, after `fn`.
    fn func_header(&mut self, rest: &str) -> R<usize> {
        let (i, rest) = index(rest, "")?;
        let rest = rest.strip_prefix('`').ok_or("expected `` `name` ``")?;
        let (name, rest) = rest.split_once('`').ok_or("expected the closing `` ` ``")?;
        let rest = rest.trim_start();
        let (kind, rest) = [
            (
                "(Plain { bounded: false })",
                FuncKind::Plain { bounded: false },
            ),
            (
                "(Plain { bounded: true })",
                FuncKind::Plain { bounded: true },
            ),
            ("(Behaviour)", FuncKind::Behaviour),
            ("(Hook)", FuncKind::Hook),
            ("(Detector)", FuncKind::Detector),
            ("(Handler)", FuncKind::Handler),
        ]
        .iter()
        .find_map(|(t, k)| rest.strip_prefix(t).map(|r| (*k, r)))
        .ok_or(
            "expected a kind: (Plain { bounded: … }), (Behaviour), (Hook), (Detector) or (Handler)",
        )?;
        let (sig, rest) = rest
            .split_once(" registers")
            .ok_or("expected `N registers`")?;
        let (sig, regs) = sig.rsplit_once(", ").ok_or("expected `, N registers`")?;
        let regs = regs.trim().parse().map_err(|_| "a bad register count")?;
        let (_, params, ret) = self.signature(sig.trim())?;
        let bound = match rest.trim().strip_prefix(", bound ") {
            Some(b) => b.trim().parse().map_err(|_| "a bad bound")?,
            None if rest.trim().is_empty() => 0,
            None => return Err(format!("unexpected `{}`", rest.trim())),
        };
        let func = Func {
            name: name.to_string(),
            kind,
            params,
            ret,
            regs,
            bound,
            code: Vec::new(),
            lines: Vec::new(),
            locals: Vec::new(),
        };
        put(
            &mut self.funcs,
            i,
            FuncRows {
                func,
                next_pc: 0,
                last_line: None,
            },
        )?;
        Ok(i)
    }

    /// `local rN `name` type FROM..TO`: a local's debug information.
    fn local(&mut self, fi: usize, body: &str) -> R<()> {
        let err = || format!("expected `local rN `name` type FROM..TO`, found `local {body}`");
        let (reg, rest) = body.split_once(' ').ok_or_else(err)?;
        let reg: u16 = reg
            .strip_prefix('r')
            .and_then(|r| r.parse().ok())
            .filter(|&r| r < 256)
            .ok_or_else(err)?;
        let rest = rest.trim_start().strip_prefix('`').ok_or_else(err)?;
        let (name, rest) = rest.split_once('`').ok_or_else(err)?;
        let (ty, range) = rest.trim().rsplit_once(' ').ok_or_else(err)?;
        let (from, to) = range.split_once("..").ok_or_else(err)?;
        let (from, to) = (
            from.parse().map_err(|_| err())?,
            to.parse().map_err(|_| err())?,
        );
        let ty = self.ty(ty.trim())?;
        let rows = self.funcs[fi].as_mut().ok_or("no function")?;
        rows.func.locals.push(Local {
            name: name.to_string(),
            reg,
            ty,
            from,
            to,
        });
        Ok(())
    }

    /// `PPPP  [Lnn] Mnemonic operands`.
    fn code_line(&mut self, fi: usize, body: &str) -> R<()> {
        let (pc, rest) = body.split_once(' ').unwrap_or((body, ""));
        let pc: usize = pc
            .parse()
            .map_err(|_| format!("expected an instruction `PPPP Mnemonic …`, found `{body}`"))?;
        let mut rest = rest.trim_start();
        let mut line = None;
        if let Some(l) = rest.strip_prefix('L') {
            let end = l.find(' ').unwrap_or(l.len());
            if let Ok(n) = l[..end].parse::<u32>() {
                line = Some(n);
                rest = l[end..].trim_start();
            }
        }
        let (mnemonic, operands) = rest.split_once(' ').unwrap_or((rest, ""));
        let op = OPS
            .iter()
            .find(|o| o.name == mnemonic)
            .ok_or_else(|| format!("no instruction `{mnemonic}`"))?;
        let mut p = Parser::new(operands.trim());
        let mut word = op.code as u32;
        let mut shift = 8;
        for (k, (name, kind)) in op.operands.iter().enumerate() {
            if k > 0 {
                p.expect(",")?;
            }
            let (value, bits) = self
                .operand(&mut p, *kind)
                .map_err(|e| format!("{mnemonic} operand `{name}`: {e}"))?;
            word |= (value & ((1 << bits) - 1)) << shift;
            shift += bits;
        }
        p.end()?;
        let ins = Instr::decode(word).ok_or("the operands do not encode")?;
        let rows = self.funcs[fi].as_mut().ok_or("no function")?;
        if pc != rows.next_pc {
            return Err(format!(
                "pc {pc:04} out of order (expected {:04})",
                rows.next_pc
            ));
        }
        if let Some(l) = line {
            if rows.last_line != Some(l) {
                rows.func.lines.push((pc as u32, l));
                rows.last_line = Some(l);
            }
        }
        rows.func.code.push(ins);
        rows.next_pc += 1;
        Ok(())
    }

    /// One operand's bits and width.
    fn operand(&self, p: &mut Parser, kind: OperandKind) -> R<(u32, u32)> {
        let num = |p: &mut Parser, prefix: &str| -> R<u32> {
            p.skip_ws();
            if !p.eat(prefix) {
                return Err(format!("expected `{prefix}N`"));
            }
            let n = p.number()?;
            u32::try_from(n)
                .ok()
                .filter(|&n| n <= u16::MAX as u32)
                .ok_or_else(|| format!("`{prefix}{n}` is out of range"))
        };
        let v = match kind {
            OperandKind::Reg => (num(p, "r")?, 8),
            OperandKind::Const => (num(p, "k")?, 16),
            OperandKind::Func => (num(p, "fn")?, 16),
            OperandKind::Native => (num(p, "n")?, 16),
            OperandKind::Extern => (num(p, "x")?, 16),
            OperandKind::Global => (num(p, "g")?, 16),
            OperandKind::Sensor => (num(p, "s")?, 16),
            OperandKind::Site => (num(p, "w")?, 16),
            OperandKind::Type => (num(p, "t")?, 16),
            OperandKind::Event => {
                let w = p.word();
                (self.event(w)?, 16)
            }
            OperandKind::Behaviour => {
                let w = p.word();
                (self.behaviour(w)?, 16)
            }
            OperandKind::Jump | OperandKind::Imm16 => (p.signed(-32768, 32767)? as u32, 16),
            OperandKind::ShortJump | OperandKind::Imm8 => (p.signed(-128, 127)? as u32, 8),
            OperandKind::Count => (p.signed(0, 255)? as u32, 8),
            OperandKind::Trips => (p.signed(0, 65535)? as u32, 16),
        };
        if kind == OperandKind::Reg && v.0 > 255 {
            return Err(format!("r{} is past r255", v.0));
        }
        p.annotation();
        Ok(v)
    }

    fn event(&self, w: &str) -> R<u32> {
        let names = self
            .events
            .iter()
            .map(|e| e.as_ref().map(|e| e.name.as_str()));
        sigiled(w, '@', "event", names)
    }

    fn behaviour(&self, w: &str) -> R<u32> {
        let names = self
            .behaviours
            .iter()
            .map(|b| b.as_ref().map(|b| b.name.as_str()));
        sigiled(w, '$', "behaviour", names)
    }

    fn resource(&self, name: &str) -> R<u32> {
        let names = self.resources.iter().map(|r| r.as_deref());
        by_name_or_number(name, names).ok_or_else(|| format!("no resource `{name}`"))
    }

    fn sensor(&self, name: &str) -> R<u32> {
        let names = self
            .sensors
            .iter()
            .map(|s| s.as_ref().map(|s| s.name.as_str()));
        by_name_or_number(name, names).ok_or_else(|| format!("no sensor `{name}`"))
    }

    /// A type by the name the listing prints: a scalar, `()`, a record or
    /// enum by name, `[T; N]` for a list in the type table.
    fn ty(&self, name: &str) -> R<Type> {
        let name = name.trim();
        if name == "()" {
            return Ok(Type::Unit);
        }
        if let Some(t) = Type::from_name(name) {
            return Ok(t);
        }
        for (i, d) in self.types.iter().enumerate() {
            let Some(d) = d else { continue };
            let t = d.as_type(i as u16);
            let shown = match d {
                TypeDef::Record { name, .. } | TypeDef::Enum { name, .. } => name.clone(),
                TypeDef::List { .. } | TypeDef::Map { .. } => self.type_name(t),
            };
            if shown == name {
                return Ok(t);
            }
        }
        Err(format!(
            "no type `{name}` (composite types must be in `; types` first)"
        ))
    }

    fn type_name(&self, t: Type) -> String {
        let defs: Vec<TypeDef> = self
            .types
            .iter()
            .map(|d| {
                d.clone().unwrap_or(TypeDef::Enum {
                    name: "?".into(),
                    variants: Vec::new(),
                })
            })
            .collect();
        crate::type_name(&defs, t)
    }

    fn type_def(&self, rest: &str) -> R<TypeDef> {
        if let Some(r) = rest.strip_prefix("type ") {
            let (name, fields) = r.split_once(" = {").ok_or("expected `type Name = { … }`")?;
            let fields = fields.trim().strip_suffix('}').ok_or("expected `}`")?;
            Ok(TypeDef::Record {
                name: name.trim().to_string(),
                fields: self.fields(fields)?,
            })
        } else if let Some(r) = rest.strip_prefix("enum ") {
            let (name, vs) = r.split_once('{').ok_or("expected `enum Name { … }`")?;
            let vs = vs.trim().strip_suffix('}').ok_or("expected `}`")?;
            Ok(TypeDef::Enum {
                name: name.trim().to_string(),
                variants: list(vs).map(String::from).collect(),
            })
        } else if let Some(r) = rest.strip_prefix("map t") {
            let (pair, cap) = r.split_once(';').ok_or("expected `map tN; CAP`")?;
            Ok(TypeDef::Map {
                pair: pair.trim().parse().map_err(|_| "a bad pair type")?,
                cap: cap.trim().parse().map_err(|_| "a bad capacity")?,
            })
        } else if let Some(r) = rest.strip_prefix('[') {
            let (elem, cap) = r
                .strip_suffix(']')
                .and_then(|r| r.rsplit_once(';'))
                .ok_or("expected `[T; N]`")?;
            Ok(TypeDef::List {
                elem: self.ty(elem)?,
                cap: cap.trim().parse().map_err(|_| "a bad capacity")?,
            })
        } else {
            Err(format!(
                "expected `type`, `enum`, `map tN; N` or `[T; N]`, found `{rest}`"
            ))
        }
    }

    /// `a: int, b: Pose`.
    fn fields(&self, text: &str) -> R<Vec<(String, Type)>> {
        split_top(text)
            .into_iter()
            .map(|f| {
                let (n, t) = f
                    .split_once(':')
                    .ok_or_else(|| format!("expected `name: type` in `{f}`"))?;
                Ok((n.trim().to_string(), self.ty(t)?))
            })
            .collect()
    }

    /// `name(types) -> type`.
    fn signature(&self, text: &str) -> R<(String, Vec<Type>, Type)> {
        let (name, rest) = text.split_once('(').ok_or("expected `name(…) -> type`")?;
        let (params, ret) = rest.rsplit_once(") -> ").ok_or("expected `) -> type`")?;
        let params = split_top(params)
            .into_iter()
            .map(|t| self.ty(t))
            .collect::<R<Vec<Type>>>()?;
        Ok((name.trim().to_string(), params, self.ty(ret)?))
    }

    fn source(&self, text: &str) -> R<EventSource> {
        if text == "raised" {
            return Ok(EventSource::None);
        }
        if let Some(r) = text.strip_prefix("at ") {
            return Ok(EventSource::At { time_us: clock(r)? });
        }
        if let Some(r) = text.strip_prefix("every ") {
            let (period, from) = match r.split_once(" from ") {
                Some((p, f)) => (p, Some(clock(f)?)),
                None => (r, None),
            };
            let period_us = crate::duration::parse(period.trim())
                .ok_or_else(|| format!("a bad period `{period}`"))?;
            return Ok(match from {
                Some(from_us) => EventSource::EveryFrom { period_us, from_us },
                None => EventSource::Every { period_us },
            });
        }
        if let Some(r) = text.strip_prefix("detector ") {
            let (f, rest) = r
                .split_once(" on [")
                .ok_or("expected `detector fnN on [sensors]`")?;
            let inputs = list(rest.trim_end_matches(']'))
                .map(|s| self.sensor(s))
                .collect::<R<Vec<u32>>>()?;
            return Ok(EventSource::Detector {
                func: func_ref(f)?,
                inputs,
            });
        }
        Err(format!(
            "expected `raised`, `at`, `every` or `detector`, found `{text}`"
        ))
    }

    fn finish(self) -> R<Module> {
        let mut m = self.module;
        m.types = done(self.types, "type")?;
        m.consts = done(self.consts, "constant")?;
        m.sensors = done(self.sensors, "sensor")?;
        m.externs = done(self.externs, "extern")?;
        m.natives = done(self.natives, "native")?;
        m.resources = done(self.resources, "resource")?;
        m.globals = done(self.globals, "global")?;
        m.events = done(self.events, "event")?;
        m.behaviours = done(self.behaviours, "behaviour")?;
        m.rules = done(self.rules, "rule")?;
        m.funcs = done(self.funcs, "function")?
            .into_iter()
            .map(|r| r.func)
            .collect();
        Ok(m)
    }
}

/// Constants as the listing writes them, separated by commas: `int 5,
/// float 2.5, string "a, b", t0 [float 1.0, float 2.0]` (empty for none).
///
/// # Errors
///
/// What did not read.
pub fn constants(text: &str) -> Result<Vec<Const>, String> {
    let mut p = Parser::new(text);
    let mut out = Vec::new();
    p.skip_ws();
    if p.s.is_empty() {
        return Ok(out);
    }
    loop {
        out.push(p.konst()?);
        p.skip_ws();
        if p.s.is_empty() {
            return Ok(out);
        }
        p.expect(",")?;
    }
}

/// `@Name` or `@3` (with `sigil`), as an index into a table of `names`.
fn sigiled<'a>(
    w: &str,
    sigil: char,
    what: &str,
    names: impl Iterator<Item = Option<&'a str>>,
) -> R<u32> {
    let name = w
        .strip_prefix(sigil)
        .ok_or_else(|| format!("expected `{sigil}Name` for a {what}, found `{w}`"))?;
    by_name_or_number(name, names).ok_or_else(|| format!("no {what} `{sigil}{name}`"))
}

fn by_name_or_number<'a>(
    name: &str,
    mut names: impl Iterator<Item = Option<&'a str>>,
) -> Option<u32> {
    if let Ok(i) = name.parse::<u32>() {
        return Some(i);
    }
    names.position(|n| n == Some(name)).map(|i| i as u32)
}

fn func_ref(w: &str) -> R<u32> {
    w.trim()
        .strip_prefix("fn")
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| format!("expected `fnN`, found `{w}`"))
}

/// `a, b, c` (empty for nothing).
fn list(text: &str) -> impl Iterator<Item = &str> {
    text.split(',').map(str::trim).filter(|s| !s.is_empty())
}

/// Splits at commas outside brackets: `int, [P; 2], Pose`.
fn split_top(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut depth, mut start) = (0i32, 0);
    for (i, c) in text.char_indices() {
        match c {
            '[' | '{' | '(' => depth += 1,
            ']' | '}' | ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(text[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    let last = text[start..].trim();
    if !last.is_empty() {
        out.push(last);
    }
    out
}

/// `09:00`, `09:00:30`, `09:00:30.000250`.
fn clock(text: &str) -> R<i64> {
    let bad = || format!("a bad time of day `{text}`");
    let (hms, frac) = text.trim().split_once('.').unwrap_or((text.trim(), ""));
    let parts: Vec<&str> = hms.split(':').collect();
    if !(2..=3).contains(&parts.len()) {
        return Err(bad());
    }
    let n = |s: &str| s.parse::<i64>().map_err(|_| bad());
    let (h, m) = (n(parts[0])?, n(parts[1])?);
    let s = parts.get(2).map_or(Ok(0), |s| n(s))?;
    let f = if frac.is_empty() {
        0
    } else if frac.len() == 6 {
        n(frac)?
    } else {
        return Err(bad());
    };
    Ok(((h * 60 + m) * 60 + s) * 1_000_000 + f)
}

/// A cursor over one row's operands or a constant.
struct Parser<'a> {
    s: &'a str,
}

impl<'a> Parser<'a> {
    fn new(s: &'a str) -> Self {
        Parser { s }
    }
    fn skip_ws(&mut self) {
        self.s = self.s.trim_start();
    }
    fn eat(&mut self, t: &str) -> bool {
        self.skip_ws();
        match self.s.strip_prefix(t) {
            Some(r) => {
                self.s = r;
                true
            }
            None => false,
        }
    }
    fn expect(&mut self, t: &str) -> R<()> {
        if self.eat(t) {
            Ok(())
        } else {
            Err(format!("expected `{t}` at `{}`", self.s))
        }
    }
    fn end(&mut self) -> R<()> {
        self.skip_ws();
        if self.s.is_empty() {
            Ok(())
        } else {
            Err(format!("unexpected `{}`", self.s))
        }
    }
    /// Up to the next space or comma.
    fn word(&mut self) -> &'a str {
        self.skip_ws();
        let end = self
            .s
            .find(|c: char| c.is_whitespace() || c == ',' || c == ']')
            .unwrap_or(self.s.len());
        let (w, r) = self.s.split_at(end);
        self.s = r;
        w
    }
    fn number(&mut self) -> R<u64> {
        let end = self
            .s
            .find(|c: char| !c.is_ascii_digit())
            .unwrap_or(self.s.len());
        let (n, r) = self.s.split_at(end);
        self.s = r;
        n.parse()
            .map_err(|_| format!("expected a number at `{n}{r}`"))
    }
    fn signed(&mut self, lo: i64, hi: i64) -> R<i64> {
        let w = self.word();
        let v: i64 = w
            .strip_prefix('+')
            .unwrap_or(w)
            .parse()
            .map_err(|_| format!("expected a number, found `{w}`"))?;
        if !(lo..=hi).contains(&v) {
            return Err(format!("{v} is outside {lo}..={hi}"));
        }
        Ok(v)
    }
    /// What the listing adds for the reader: `(…)`, `<…>`, `-> 0012`.
    fn annotation(&mut self) {
        loop {
            self.skip_ws();
            if self.s.starts_with("->") {
                self.s = &self.s[2..];
                let _ = self.word();
            } else if self.s.starts_with('(') {
                self.s = skip_group(self.s, '(', ')');
            } else if self.s.starts_with('<') {
                self.s = skip_group(self.s, '<', '>');
            } else {
                return;
            }
        }
    }
    /// `int 5`, `float 2.5`, `string "a\n"`, `t0 [float 1.0, …]`.
    fn konst(&mut self) -> R<Const> {
        self.skip_ws();
        if self.eat("int ") {
            let w = self.word();
            return w
                .parse()
                .map(Const::Int)
                .map_err(|_| format!("a bad int `{w}`"));
        }
        if self.eat("float ") {
            let w = self.word();
            return w
                .parse()
                .map(Const::Float)
                .map_err(|_| format!("a bad float `{w}`"));
        }
        if self.eat("string ") {
            return self.string().map(Const::Str);
        }
        if self.eat("t") {
            let t = self.number()?;
            let t = u16::try_from(t).map_err(|_| "a type index past t65535")?;
            self.expect("[")?;
            let mut items = Vec::new();
            if !self.eat("]") {
                loop {
                    items.push(self.konst()?);
                    if self.eat("]") {
                        break;
                    }
                    self.expect(",")?;
                }
            }
            return Ok(Const::Agg(t, items));
        }
        Err(format!(
            "expected a constant (`int`, `float`, `string`, `tN [...]`) at `{}`",
            self.s
        ))
    }
    /// A string as Rust's `{:?}` writes it.
    fn string(&mut self) -> R<String> {
        self.skip_ws();
        let mut chars = self.s.char_indices();
        if !matches!(chars.next(), Some((_, '"'))) {
            return Err("expected `\"`".into());
        }
        let mut out = String::new();
        while let Some((i, c)) = chars.next() {
            match c {
                '"' => {
                    self.s = &self.s[i + 1..];
                    return Ok(out);
                }
                '\\' => {
                    let (_, e) = chars.next().ok_or("an escape at the end")?;
                    match e {
                        'n' => out.push('\n'),
                        'r' => out.push('\r'),
                        't' => out.push('\t'),
                        '0' => out.push('\0'),
                        '\\' | '"' | '\'' => out.push(e),
                        'u' => {
                            let rest = &self.s[i + 2..];
                            let close = rest.find('}').ok_or("an unclosed `\\u{`")?;
                            let hex = rest
                                .strip_prefix('{')
                                .map(|r| &r[..close - 1])
                                .ok_or("expected `\\u{…}`")?;
                            let code =
                                u32::from_str_radix(hex, 16).map_err(|_| "a bad `\\u{…}`")?;
                            out.push(char::from_u32(code).ok_or("not a character")?);
                            for _ in 0..=close {
                                chars.next();
                            }
                        }
                        _ => return Err(format!("an unknown escape `\\{e}`")),
                    }
                }
                c => out.push(c),
            }
        }
        Err("an unclosed string".into())
    }
}

/// `s` after the group it starts with, strings and nesting respected.
fn skip_group(s: &str, open: char, close: char) -> &str {
    let mut depth = 0;
    let mut in_str = false;
    let mut escaped = false;
    for (i, c) in s.char_indices() {
        if in_str {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_str = false,
                _ => {}
            }
            continue;
        }
        if c == '"' {
            in_str = true;
        } else if c == open {
            depth += 1;
        } else if c == close {
            depth -= 1;
            if depth == 0 {
                return &s[i + c.len_utf8()..];
            }
        }
    }
    ""
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disasm::disassemble;

    const SMALL: &str = "
; RPL module `t.rpl`, format version 2

; types
  t0    type P = { x: float, y: float }
  t1    [P; 4]

; constants
  k0    string \"a \\\"b\\\"\\n\\u{1b}\"
  k1    t0 [float 1.5, float -0.0]
  k2    float NaN

; events
  @0    Fault(behaviour: string, message: string) raised
  @1    Tick() every 1h30min from 06:00:30
  @2    Noon() at 12:00:00.000250

; behaviours
  $0    B(n: int, p: P) uses [] body fn0

; when sites
  3

; rules
  #0    level 2 preempts [1]
        [0] @Tick fn1
          [1] @Noon fn1 in [0]

fn0 `$B` (Behaviour) (int, P) -> (), 4 registers
  0000  L3     LoadK       r2, k0 (string \"a, (b)\")
  0001         JmpLtI      r0, r0, -2 -> 0000
  0002  L4     Join        $B, r0
  0003         RetNone

fn1 `h` (Handler) () -> bool, 1 registers, bound 2
  0000         LoadI       r0, 1
  0001         Ret         r0
";

    #[test]
    fn a_listing_assembles_and_prints_back() {
        let m = assemble(SMALL).expect("assembles");
        assert_eq!(m.source_name, "t.rpl");
        assert_eq!(m.consts[0], Const::Str("a \"b\"\n\u{1b}".into()));
        assert_eq!(m.sites, 3);
        assert_eq!(
            m.events[1].source,
            EventSource::EveryFrom {
                period_us: 5_400_000_000,
                from_us: 21_630_000_000
            }
        );
        assert_eq!(
            m.events[2].source,
            EventSource::At {
                time_us: 43_200_000_250
            }
        );
        assert_eq!(m.rules[0].handlers[1].parent, Some(0));
        assert_eq!(m.funcs[0].lines, vec![(0, 3), (2, 4)]);
        assert_eq!(m.funcs[1].bound, 2);
        // The listing of the assembled module assembles to the same module.
        let again = assemble(&disassemble(&m)).expect("its own listing assembles");
        assert_eq!(format!("{again:?}"), format!("{m:?}"));
    }

    #[test]
    fn errors_name_their_line() {
        let e = assemble("; constants\n  k0 int 1\n  k1 bool 2\n").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(e.message.contains("expected a constant"), "{e}");
        let e = assemble("fn0 `f` (Hook) () -> (), 1 registers\n  0000 Nope r0\n").unwrap_err();
        assert_eq!((e.line, e.message.as_str()), (2, "no instruction `Nope`"));
        let e =
            assemble("fn0 `f` (Hook) () -> (), 1 registers\n  0000 Move r0, r256\n").unwrap_err();
        assert!(e.message.contains("r256"), "{e}");
        let e = assemble("; constants\n  k1 int 1\n").unwrap_err();
        assert!(e.message.contains("constant 0 is missing"), "{e}");
        let e = assemble("  k0 int 1\n").unwrap_err();
        assert!(e.message.contains("outside any section"), "{e}");
    }

    #[test]
    fn a_later_row_replaces_an_earlier_one() {
        let m = assemble("; constants\n  k0 int 1\n; constants\n  k0 int 2\n").expect("ok");
        assert_eq!(m.consts, vec![Const::Int(2)]);
    }
}
