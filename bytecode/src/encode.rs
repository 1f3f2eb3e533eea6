//! Writes a [`Module`] in the binary format that `spec/bytecode.md`
//! describes: a 16-byte header, then the sections in a fixed order.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::crc::crc32;
use crate::module::*;
use crate::{Type, TypeDef};

/// The first four bytes of every module file.
pub const MAGIC: [u8; 4] = *b"RPLC";
/// The format version this crate writes and reads.
pub const VERSION: u16 = 3;
/// Header size in bytes: magic, version, flags, payload length, checksum.
pub const HEADER_LEN: usize = 16;
/// Header flag: the payload ends with the debug section (locals).
pub const FLAG_DEBUG: u16 = 1;

/// The bytes of `module`.
pub fn encode(module: &Module) -> Vec<u8> {
    let mut w = Writer::default();
    w.payload(module);
    let debug = module.funcs.iter().any(|f| !f.locals.is_empty());
    if debug {
        w.debug(module);
    }
    frame_with(&w.out, if debug { FLAG_DEBUG } else { 0 })
}

/// `payload` behind a valid header (magic, version, length, checksum):
/// what [`encode`] writes around the tables, and what a fuzzer puts
/// around mutated tables so that they reach the decoder's sections.
pub fn frame(payload: &[u8]) -> Vec<u8> {
    frame_with(payload, 0)
}

/// [`frame`] with header flags.
pub fn frame_with(payload: &[u8], flags: u16) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&crc32(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

pub(crate) fn type_tag(t: Type) -> u8 {
    match t {
        Type::Unit => 0,
        Type::Int => 1,
        Type::Float => 2,
        Type::Bool => 3,
        Type::String => 4,
        Type::Duration => 5,
        Type::Record(_) => 6,
        Type::List(_) => 7,
        Type::Enum(_) => 8,
        Type::Map(_) => 9,
    }
}

pub(crate) fn func_kind_tag(k: FuncKind) -> u8 {
    match k {
        FuncKind::Plain { bounded: false } => 0,
        FuncKind::Plain { bounded: true } => 1,
        FuncKind::Behaviour => 2,
        FuncKind::Hook => 3,
        FuncKind::Detector => 4,
        FuncKind::Handler => 5,
    }
}

#[derive(Default)]
struct Writer {
    out: Vec<u8>,
}

impl Writer {
    fn u8(&mut self, b: u8) {
        self.out.push(b);
    }

    fn uvar(&mut self, mut v: u64) {
        loop {
            let byte = (v & 0x7F) as u8;
            v >>= 7;
            if v == 0 {
                self.out.push(byte);
                return;
            }
            self.out.push(byte | 0x80);
        }
    }

    fn svar(&mut self, v: i64) {
        self.uvar(((v << 1) ^ (v >> 63)) as u64);
    }

    fn len(&mut self, n: usize) {
        self.uvar(n as u64);
    }

    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.out.extend_from_slice(s.as_bytes());
    }

    fn ty(&mut self, t: Type) {
        self.u8(type_tag(t));
        if let Some(i) = t.def() {
            self.uvar(i.into());
        }
    }

    fn type_def(&mut self, d: &TypeDef) {
        match d {
            TypeDef::Record { name, fields } => {
                self.u8(0);
                self.str(name);
                self.len(fields.len());
                for (f, t) in fields {
                    self.str(f);
                    self.ty(*t);
                }
            }
            TypeDef::List { elem, cap } => {
                self.u8(1);
                self.ty(*elem);
                self.uvar((*cap).into());
            }
            TypeDef::Enum { name, variants } => {
                self.u8(2);
                self.str(name);
                self.len(variants.len());
                for v in variants {
                    self.str(v);
                }
            }
            TypeDef::Map { pair, cap } => {
                self.u8(3);
                self.uvar((*pair).into());
                self.uvar((*cap).into());
            }
        }
    }

    fn types(&mut self, ts: &[Type]) {
        self.len(ts.len());
        for t in ts {
            self.ty(*t);
        }
    }

    fn opt(&mut self, v: Option<u32>) {
        self.uvar(v.map_or(0, |x| x as u64 + 1));
    }

    fn konst(&mut self, c: &Const) {
        match c {
            Const::Int(i) => {
                self.u8(0);
                self.svar(*i);
            }
            Const::Float(x) => {
                self.u8(1);
                self.out.extend_from_slice(&x.to_bits().to_le_bytes());
            }
            Const::Str(s) => {
                self.u8(2);
                self.str(s);
            }
            Const::Agg(t, items) => {
                self.u8(3);
                self.uvar((*t).into());
                self.len(items.len());
                for c in items {
                    self.konst(c);
                }
            }
        }
    }

    fn indices(&mut self, v: &[u32]) {
        self.len(v.len());
        for x in v {
            self.uvar(*x as u64);
        }
    }

    fn payload(&mut self, m: &Module) {
        self.str(&m.source_name);
        self.len(m.files.len());
        for (name, line) in &m.files {
            self.str(name);
            self.uvar((*line).into());
        }
        self.len(m.types.len());
        for d in &m.types {
            self.type_def(d);
        }
        self.len(m.consts.len());
        for c in &m.consts {
            self.konst(c);
        }
        self.len(m.natives.len());
        for n in &m.natives {
            self.str(&n.name);
            self.u8(n.variadic as u8);
            self.types(&n.params);
            self.ty(n.ret);
        }
        self.len(m.externs.len());
        for x in &m.externs {
            self.str(&x.name);
            self.u8(x.is_async as u8);
            self.types(&x.params);
            self.ty(x.ret);
        }
        self.len(m.sensors.len());
        for s in &m.sensors {
            self.str(&s.name);
            self.ty(s.ty);
        }
        self.len(m.resources.len());
        for r in &m.resources {
            self.str(r);
        }
        self.len(m.globals.len());
        for g in &m.globals {
            self.str(&g.name);
            self.ty(g.ty);
            self.konst(&g.init);
        }
        self.len(m.funcs.len());
        for f in &m.funcs {
            self.str(&f.name);
            self.u8(func_kind_tag(f.kind));
            self.types(&f.params);
            self.ty(f.ret);
            self.uvar(f.regs as u64);
            self.uvar(f.bound as u64);
            self.len(f.code.len());
            for i in &f.code {
                self.out.extend_from_slice(&i.encode().to_le_bytes());
            }
            self.len(f.lines.len());
            let mut prev = 0u32;
            for &(pc, line) in &f.lines {
                self.uvar(pc.wrapping_sub(prev) as u64);
                self.uvar(line as u64);
                prev = pc;
            }
        }
        self.len(m.events.len());
        for e in &m.events {
            self.str(&e.name);
            self.len(e.outputs.len());
            for (n, t) in &e.outputs {
                self.str(n);
                self.ty(*t);
            }
            match &e.source {
                EventSource::Detector { func, inputs } => {
                    self.u8(0);
                    self.uvar(*func as u64);
                    self.indices(inputs);
                }
                EventSource::Every { period_us } => {
                    self.u8(1);
                    self.svar(*period_us);
                }
                EventSource::At { time_us } => {
                    self.u8(2);
                    self.svar(*time_us);
                }
                EventSource::None => self.u8(3),
                EventSource::EveryFrom { period_us, from_us } => {
                    self.u8(4);
                    self.svar(*period_us);
                    self.svar(*from_us);
                }
            }
        }
        self.len(m.behaviours.len());
        for b in &m.behaviours {
            self.str(&b.name);
            self.len(b.params.len());
            for (n, t) in &b.params {
                self.str(n);
                self.ty(*t);
            }
            self.indices(&b.uses);
            self.uvar(b.body as u64);
            self.opt(b.hooks.on_suspend);
            self.opt(b.hooks.on_resume);
            self.opt(b.hooks.on_quit);
            self.uvar(b.instances as u64);
        }
        self.len(m.rules.len());
        for r in &m.rules {
            self.uvar(r.level as u64);
            self.indices(&r.preempts);
            self.len(r.handlers.len());
            for h in &r.handlers {
                self.uvar(h.event as u64);
                self.opt(h.parent);
                self.uvar(h.func as u64);
            }
            self.uvar(r.parallel as u64);
            match r.overflow {
                Overflow::Drop => self.u8(0),
                Overflow::Queue(n) => {
                    self.u8(1);
                    self.uvar(n as u64);
                }
                Overflow::Latest => self.u8(2),
            }
        }
        self.uvar(m.sites as u64);
    }

    /// Section 14, behind [`FLAG_DEBUG`]: each function's locals.
    fn debug(&mut self, m: &Module) {
        for f in &m.funcs {
            self.len(f.locals.len());
            for l in &f.locals {
                self.str(&l.name);
                self.uvar(l.reg as u64);
                self.ty(l.ty);
                self.uvar(l.from as u64);
                self.uvar(l.to.saturating_sub(l.from) as u64);
            }
        }
    }
}
