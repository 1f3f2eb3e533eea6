//! Reads the binary format back, defensively: every read is bounds-checked,
//! every count is checked against what is left of the input and against a
//! limit, and every error names the byte offset and the broken rule. A
//! decoded module still has to pass the verifier before it runs.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::crc::crc32;
use crate::encode::{HEADER_LEN, MAGIC, VERSION};
use crate::instr::Instr;
use crate::module::*;
use crate::{Type, TypeDef};
use core::fmt;

pub use crate::limits::{MAX_CODE, MAX_LIST, MAX_MODULE_BYTES, MAX_NESTING, MAX_STRING, MAX_TABLE};

/// Why a module file was rejected.
#[derive(Clone, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // the fields are named for what they hold; Display words each
pub enum DecodeErrorKind {
    /// Not an RPL module: the first bytes are not `RPLC`.
    BadMagic,
    /// A format version this decoder does not read.
    UnsupportedVersion(u16),
    /// Header flags this decoder does not know.
    UnknownFlags(u16),
    /// The input ends before `needed` more bytes.
    Truncated { needed: usize },
    /// The header's length is not the file's.
    LengthMismatch { header: usize, actual: usize },
    /// The checksum does not match the contents.
    ChecksumMismatch { header: u32, actual: u32 },
    /// The file is over the format's size limit.
    TooLarge { size: usize },
    /// A variable-length integer that does not end or overflows.
    BadVarint,
    /// A string that is not UTF-8.
    BadUtf8,
    /// An unknown tag byte for `what`.
    BadTag { what: &'static str, tag: u8 },
    /// A count over the limit for `what`.
    TooMany {
        what: &'static str,
        count: u64,
        limit: usize,
    },
    /// A word that is no instruction.
    BadInstruction { func: usize, pc: usize, word: u32 },
    /// Bytes left after the last section.
    TrailingBytes { count: usize },
}

/// A rejected module: where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeError {
    /// The byte offset where it went wrong.
    pub offset: usize,
    /// What went wrong.
    pub kind: DecodeErrorKind,
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use DecodeErrorKind::*;
        write!(f, "offset {}: ", self.offset)?;
        match &self.kind {
            BadMagic => write!(f, "not an RPL module (the file must start with `RPLC`)"),
            UnsupportedVersion(v) => write!(
                f,
                "format version {v} is not supported (this build reads version {VERSION}): \
                 rebuild the module from its source with `rpl build`"
            ),
            UnknownFlags(x) => write!(f, "unknown header flags {x:#06x}"),
            Truncated { needed } => write!(f, "truncated: {needed} more byte(s) expected"),
            LengthMismatch { header, actual } => {
                write!(
                    f,
                    "the header says {header} payload bytes but the file has {actual}"
                )
            }
            ChecksumMismatch { header, actual } => {
                write!(f, "checksum mismatch: header {header:#010x}, payload {actual:#010x} (the file is corrupt)")
            }
            TooLarge { size } => write!(
                f,
                "module of {size} bytes is over the {MAX_MODULE_BYTES}-byte limit"
            ),
            BadVarint => write!(f, "malformed variable-length integer"),
            BadUtf8 => write!(f, "a string is not UTF-8"),
            BadTag { what, tag } => write!(f, "unknown {what} tag {tag}"),
            TooMany { what, count, limit } => {
                write!(f, "{count} {what} is over the limit of {limit}")
            }
            BadInstruction { func, pc, word } => {
                write!(
                    f,
                    "function {func}, pc {pc}: {word:#010x} is not a valid instruction"
                )
            }
            TrailingBytes { count } => {
                write!(f, "{count} unexpected byte(s) after the last section")
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// What the loader accepts, so that an embedder can load bytecode it did
/// not compile under limits of its own. The defaults are the format's
/// maxima.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecodeLimits {
    /// The largest file accepted, in bytes.
    pub module_bytes: usize,
    /// Entries per table (constants, functions, events, …), at most 65 535.
    pub table: usize,
    /// Instructions per function.
    pub code: usize,
    /// Bytes per string.
    pub string: usize,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        DecodeLimits {
            module_bytes: MAX_MODULE_BYTES,
            table: MAX_TABLE,
            code: MAX_CODE,
            string: MAX_STRING,
        }
    }
}

/// Decodes a module file under the format's own limits.
///
/// # Errors
/// Any deviation from the format, with its offset.
pub fn decode(bytes: &[u8]) -> Result<Module, DecodeError> {
    decode_with(bytes, &DecodeLimits::default())
}

/// Decodes a module file under `limits` (each capped at the format's
/// maximum).
///
/// # Errors
/// Any deviation from the format, or a table, function, string or file over
/// a limit, with its offset.
pub fn decode_with(bytes: &[u8], limits: &DecodeLimits) -> Result<Module, DecodeError> {
    let limits = DecodeLimits {
        module_bytes: limits.module_bytes.min(MAX_MODULE_BYTES),
        table: limits.table.min(MAX_TABLE),
        code: limits.code.min(MAX_CODE),
        string: limits.string.min(MAX_STRING),
    };
    let err = |offset, kind| Err(DecodeError { offset, kind });
    if bytes.len() > limits.module_bytes {
        return err(0, DecodeErrorKind::TooLarge { size: bytes.len() });
    }
    if bytes.len() < HEADER_LEN {
        if !bytes.is_empty() && !MAGIC.starts_with(&bytes[..bytes.len().min(4)]) {
            return err(0, DecodeErrorKind::BadMagic);
        }
        return err(
            bytes.len(),
            DecodeErrorKind::Truncated {
                needed: HEADER_LEN - bytes.len(),
            },
        );
    }
    if bytes[..4] != MAGIC {
        return err(0, DecodeErrorKind::BadMagic);
    }
    let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let version = u16_at(4);
    if version != VERSION {
        return err(4, DecodeErrorKind::UnsupportedVersion(version));
    }
    let flags = u16_at(6);
    if flags & !crate::encode::FLAG_DEBUG != 0 {
        return err(6, DecodeErrorKind::UnknownFlags(flags));
    }
    let len = u32_at(8) as usize;
    let payload = &bytes[HEADER_LEN..];
    if payload.len() != len {
        return err(
            8,
            DecodeErrorKind::LengthMismatch {
                header: len,
                actual: payload.len(),
            },
        );
    }
    let sum = crc32(payload);
    if sum != u32_at(12) {
        return err(
            12,
            DecodeErrorKind::ChecksumMismatch {
                header: u32_at(12),
                actual: sum,
            },
        );
    }
    let mut r = Reader {
        bytes: payload,
        pos: 0,
        base: HEADER_LEN,
        limits,
    };
    let mut m = r.module()?;
    if flags & crate::encode::FLAG_DEBUG != 0 {
        r.debug(&mut m)?;
    }
    if r.pos != payload.len() {
        return Err(r.error(DecodeErrorKind::TrailingBytes {
            count: payload.len() - r.pos,
        }));
    }
    Ok(m)
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// Offset of `bytes` in the file, for messages.
    base: usize,
    limits: DecodeLimits,
}

type R<T> = Result<T, DecodeError>;

impl Reader<'_> {
    fn error(&self, kind: DecodeErrorKind) -> DecodeError {
        DecodeError {
            offset: self.base + self.pos,
            kind,
        }
    }

    fn take(&mut self, n: usize) -> R<&[u8]> {
        if self.bytes.len() - self.pos < n {
            return Err(self.error(DecodeErrorKind::Truncated {
                needed: n - (self.bytes.len() - self.pos),
            }));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u8(&mut self) -> R<u8> {
        Ok(self.take(1)?[0])
    }

    fn uvar(&mut self) -> R<u64> {
        let start = self.pos;
        let mut v = 0u64;
        for i in 0..10 {
            let b = self.u8()?;
            if i == 9 && b > 1 {
                self.pos = start;
                return Err(self.error(DecodeErrorKind::BadVarint));
            }
            v |= ((b & 0x7F) as u64) << (7 * i);
            if b & 0x80 == 0 {
                if i > 0 && b == 0 {
                    // Over-long encodings would give one value two spellings.
                    self.pos = start;
                    return Err(self.error(DecodeErrorKind::BadVarint));
                }
                return Ok(v);
            }
        }
        self.pos = start;
        Err(self.error(DecodeErrorKind::BadVarint))
    }

    fn svar(&mut self) -> R<i64> {
        let u = self.uvar()?;
        Ok(((u >> 1) as i64) ^ -((u & 1) as i64))
    }

    /// A u32 that must fit `limit`.
    /// An index or count up to `limit` (in `u64`, so that `u32::MAX + 1`
    /// is a limit on 32-bit targets too).
    fn index(&mut self, what: &'static str, limit: u64) -> R<u32> {
        let start = self.pos;
        let v = self.uvar()?;
        match u32::try_from(v) {
            Ok(x) if v <= limit => Ok(x),
            _ => {
                self.pos = start;
                Err(self.error(DecodeErrorKind::TooMany {
                    what,
                    count: v,
                    limit: usize::try_from(limit).unwrap_or(usize::MAX),
                }))
            }
        }
    }

    /// A count of items, each at least `min_item` bytes, bounded by `limit`
    /// and by what is left of the input (so a lying count cannot make the
    /// reader allocate much).
    fn count(&mut self, what: &'static str, limit: usize, min_item: usize) -> R<usize> {
        let start = self.pos;
        let n = self.uvar()?;
        let left = (self.bytes.len() - self.pos) / min_item.max(1);
        if n > limit as u64 {
            self.pos = start;
            return Err(self.error(DecodeErrorKind::TooMany {
                what,
                count: n,
                limit,
            }));
        }
        if n as usize > left {
            return Err(self.error(DecodeErrorKind::Truncated {
                needed: n as usize * min_item.max(1) - (self.bytes.len() - self.pos),
            }));
        }
        Ok(n as usize)
    }

    fn str(&mut self) -> R<String> {
        let n = self.count("string bytes", self.limits.string, 1)?;
        let start = self.pos;
        let raw = self.take(n)?;
        match core::str::from_utf8(raw) {
            Ok(s) => Ok(s.to_owned()),
            Err(_) => {
                self.pos = start;
                Err(self.error(DecodeErrorKind::BadUtf8))
            }
        }
    }

    fn bool(&mut self, what: &'static str) -> R<bool> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            tag => {
                self.pos -= 1;
                Err(self.error(DecodeErrorKind::BadTag { what, tag }))
            }
        }
    }

    fn ty(&mut self) -> R<Type> {
        Ok(match self.u8()? {
            0 => Type::Unit,
            1 => Type::Int,
            2 => Type::Float,
            3 => Type::Bool,
            4 => Type::String,
            5 => Type::Duration,
            6 => Type::Record(self.type_index()?),
            7 => Type::List(self.type_index()?),
            8 => Type::Enum(self.type_index()?),
            9 => Type::Map(self.type_index()?),
            tag => {
                self.pos -= 1;
                return Err(self.error(DecodeErrorKind::BadTag { what: "type", tag }));
            }
        })
    }

    fn type_index(&mut self) -> R<u16> {
        Ok(self.index("type index", u16::MAX.into())? as u16)
    }

    fn type_def(&mut self) -> R<TypeDef> {
        Ok(match self.u8()? {
            0 => {
                let name = self.str()?;
                let fields = self.named_types()?;
                TypeDef::Record { name, fields }
            }
            1 => {
                let elem = self.ty()?;
                let cap = self.index("list capacity", u16::MAX.into())? as u16;
                TypeDef::List { elem, cap }
            }
            2 => {
                let name = self.str()?;
                let n = self.count("variants", MAX_TABLE, 1)?;
                let variants = (0..n).map(|_| self.str()).collect::<R<_>>()?;
                TypeDef::Enum { name, variants }
            }
            3 => {
                let pair = self.type_index()?;
                let cap = self.index("map capacity", u16::MAX.into())? as u16;
                TypeDef::Map { pair, cap }
            }
            tag => {
                self.pos -= 1;
                return Err(self.error(DecodeErrorKind::BadTag {
                    what: "type definition",
                    tag,
                }));
            }
        })
    }

    fn types(&mut self) -> R<Vec<Type>> {
        let n = self.count("types", MAX_LIST, 1)?;
        (0..n).map(|_| self.ty()).collect()
    }

    fn named_types(&mut self) -> R<Vec<(String, Type)>> {
        let n = self.count("named values", MAX_LIST, 2)?;
        (0..n).map(|_| Ok((self.str()?, self.ty()?))).collect()
    }

    fn indices(&mut self, what: &'static str) -> R<Vec<u32>> {
        let n = self.count(what, self.limits.table, 1)?;
        (0..n).map(|_| self.index(what, u32::MAX.into())).collect()
    }

    fn opt(&mut self, what: &'static str) -> R<Option<u32>> {
        // `None` is 0 and `Some(x)` is `x + 1`, so the largest is 2^32.
        let start = self.pos;
        let v = self.uvar()?;
        match v.checked_sub(1).map(u32::try_from) {
            None => Ok(None),
            Some(Ok(x)) => Ok(Some(x)),
            Some(Err(_)) => {
                self.pos = start;
                Err(self.error(DecodeErrorKind::TooMany {
                    what,
                    count: v,
                    limit: usize::try_from(u64::from(u32::MAX) + 1).unwrap_or(usize::MAX),
                }))
            }
        }
    }

    fn konst(&mut self) -> R<Const> {
        self.konst_at(0)
    }

    fn konst_at(&mut self, depth: usize) -> R<Const> {
        Ok(match self.u8()? {
            0 => Const::Int(self.svar()?),
            1 => {
                let b = self.take(8)?;
                Const::Float(f64::from_bits(u64::from_le_bytes(
                    b.try_into().unwrap_or([0; 8]),
                )))
            }
            2 => Const::Str(self.str()?),
            3 if depth < MAX_NESTING => {
                let t = self.type_index()?;
                let n = self.count("constant items", MAX_TABLE, 1)?;
                let items = (0..n).map(|_| self.konst_at(depth + 1)).collect::<R<_>>()?;
                Const::Agg(t, items)
            }
            3 => {
                return Err(self.error(DecodeErrorKind::TooMany {
                    what: "levels of nested constants",
                    count: depth as u64 + 1,
                    limit: MAX_NESTING,
                }))
            }
            tag => {
                self.pos -= 1;
                return Err(self.error(DecodeErrorKind::BadTag {
                    what: "constant",
                    tag,
                }));
            }
        })
    }

    fn func_kind(&mut self) -> R<FuncKind> {
        Ok(match self.u8()? {
            0 => FuncKind::Plain { bounded: false },
            1 => FuncKind::Plain { bounded: true },
            2 => FuncKind::Behaviour,
            3 => FuncKind::Hook,
            4 => FuncKind::Detector,
            5 => FuncKind::Handler,
            tag => {
                self.pos -= 1;
                return Err(self.error(DecodeErrorKind::BadTag {
                    what: "function kind",
                    tag,
                }));
            }
        })
    }

    fn func(&mut self, index: usize) -> R<Func> {
        let name = self.str()?;
        let kind = self.func_kind()?;
        let params = self.types()?;
        let ret = self.ty()?;
        let regs = self.index("registers", 256)? as u16;
        let bound = self.index("bound", u32::MAX.into())?;
        let n = self.count("instructions", self.limits.code, 4)?;
        let mut code = Vec::with_capacity(n);
        for pc in 0..n {
            let start = self.pos;
            let b = self.take(4)?;
            let word = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            match Instr::decode(word) {
                Some(i) => code.push(i),
                None => {
                    self.pos = start;
                    return Err(self.error(DecodeErrorKind::BadInstruction {
                        func: index,
                        pc,
                        word,
                    }));
                }
            }
        }
        let nl = self.count("line entries", MAX_CODE, 2)?;
        let mut lines = Vec::with_capacity(nl);
        let mut pc = 0u32;
        for _ in 0..nl {
            pc = pc.saturating_add(self.index("pc", MAX_CODE as u64)?);
            let line = self.index("line", u32::MAX.into())?;
            lines.push((pc, line));
        }
        Ok(Func {
            name,
            kind,
            params,
            ret,
            regs,
            bound,
            code,
            lines,
            locals: Vec::new(),
        })
    }

    /// Section 14: each function's locals, in function order.
    fn debug(&mut self, m: &mut Module) -> R<()> {
        for f in &mut m.funcs {
            let n = self.count("locals", self.limits.table, 5)?;
            let mut locals = Vec::with_capacity(n);
            for _ in 0..n {
                let name = self.str()?;
                let reg = self.index("register", 255)? as u16;
                let ty = self.ty()?;
                let from = self.index("pc", MAX_CODE as u64)?;
                let len = self.index("pc count", MAX_CODE as u64)?;
                locals.push(Local {
                    name,
                    reg,
                    ty,
                    from,
                    to: from.saturating_add(len),
                });
            }
            f.locals = locals;
        }
        Ok(())
    }

    fn module(&mut self) -> R<Module> {
        let source_name = self.str()?;
        let n = self.count("source files", self.limits.table, 2)?;
        let files = (0..n)
            .map(|_| Ok((self.str()?, self.index("line", u32::MAX.into())?)))
            .collect::<R<_>>()?;
        let n = self.count("types", self.limits.table, 2)?;
        let types = (0..n).map(|_| self.type_def()).collect::<R<_>>()?;
        let n = self.count("constants", self.limits.table, 2)?;
        let consts = (0..n).map(|_| self.konst()).collect::<R<_>>()?;
        let n = self.count("natives", self.limits.table, 4)?;
        let natives = (0..n)
            .map(|_| {
                let name = self.str()?;
                let variadic = self.bool("variadic flag")?;
                Ok(NativeImport {
                    name,
                    variadic,
                    params: self.types()?,
                    ret: self.ty()?,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("externs", self.limits.table, 4)?;
        let externs = (0..n)
            .map(|_| {
                let name = self.str()?;
                let is_async = self.bool("async flag")?;
                Ok(ExternDef {
                    name,
                    is_async,
                    params: self.types()?,
                    ret: self.ty()?,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("sensors", self.limits.table, 2)?;
        let sensors = (0..n)
            .map(|_| {
                Ok(SensorDef {
                    name: self.str()?,
                    ty: self.ty()?,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("resources", self.limits.table, 1)?;
        let resources = (0..n).map(|_| self.str()).collect::<R<_>>()?;
        let n = self.count("globals", self.limits.table, 4)?;
        let globals = (0..n)
            .map(|_| {
                Ok(GlobalDef {
                    name: self.str()?,
                    ty: self.ty()?,
                    init: self.konst()?,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("functions", self.limits.table, 8)?;
        let funcs = (0..n).map(|i| self.func(i)).collect::<R<_>>()?;
        let n = self.count("events", self.limits.table, 3)?;
        let events = (0..n)
            .map(|_| {
                let name = self.str()?;
                let outputs = self.named_types()?;
                let source = match self.u8()? {
                    0 => EventSource::Detector {
                        func: self.index("function", self.limits.table as u64)?,
                        inputs: self.indices("inputs")?,
                    },
                    1 => EventSource::Every {
                        period_us: self.svar()?,
                    },
                    2 => EventSource::At {
                        time_us: self.svar()?,
                    },
                    3 => EventSource::None,
                    4 => EventSource::EveryFrom {
                        period_us: self.svar()?,
                        from_us: self.svar()?,
                    },
                    tag => {
                        self.pos -= 1;
                        return Err(self.error(DecodeErrorKind::BadTag {
                            what: "event source",
                            tag,
                        }));
                    }
                };
                Ok(EventDef {
                    name,
                    outputs,
                    source,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("behaviours", self.limits.table, 7)?;
        let behaviours = (0..n)
            .map(|_| {
                Ok(BehaviourDef {
                    name: self.str()?,
                    params: self.named_types()?,
                    uses: self.indices("uses")?,
                    body: self.index("function", self.limits.table as u64)?,
                    hooks: Hooks {
                        on_suspend: self.opt("hook")?,
                        on_resume: self.opt("hook")?,
                        on_quit: self.opt("hook")?,
                    },
                    instances: self.index("instances", crate::limits::MAX_INSTANCES as u64)? as u16,
                })
            })
            .collect::<R<_>>()?;
        let n = self.count("rules", self.limits.table, 3)?;
        let rules = (0..n)
            .map(|_| {
                let level = self.index("level", u32::MAX.into())?;
                let preempts = self.indices("preempts")?;
                let nh = self.count("handlers", self.limits.table, 3)?;
                let handlers = (0..nh)
                    .map(|_| {
                        Ok(HandlerDef {
                            event: self.index("event", self.limits.table as u64)?,
                            parent: self.opt("parent")?,
                            func: self.index("function", self.limits.table as u64)?,
                        })
                    })
                    .collect::<R<_>>()?;
                let parallel = self.index("parallel", crate::limits::MAX_INSTANCES as u64)? as u16;
                let overflow = match self.u8()? {
                    0 => Overflow::Drop,
                    1 => Overflow::Queue(self.index("queue", u16::MAX.into())? as u16),
                    2 => Overflow::Latest,
                    tag => {
                        self.pos -= 1;
                        return Err(self.error(DecodeErrorKind::BadTag {
                            what: "overflow",
                            tag,
                        }));
                    }
                };
                Ok(RuleDef {
                    level,
                    preempts,
                    handlers,
                    parallel,
                    overflow,
                })
            })
            .collect::<R<_>>()?;
        let sites = self.index("sites", self.limits.table as u64)?;
        Ok(Module {
            source_name,
            files,
            types,
            consts,
            funcs,
            natives,
            externs,
            sensors,
            resources,
            globals,
            events,
            behaviours,
            rules,
            sites,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::encode;
    use crate::instr::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    fn sample() -> Module {
        Module {
            source_name: "t.rpl".into(),
            consts: vec![Const::Int(-5), Const::Float(1.5), Const::Str("hé".into())],
            funcs: vec![Func {
                name: "f".into(),
                kind: FuncKind::Plain { bounded: true },
                params: vec![Type::Int],
                ret: Type::Int,
                regs: 3,
                bound: 4,
                code: vec![
                    Instr::LoadK {
                        dst: Reg(1),
                        k: ConstIdx(0),
                    },
                    Instr::AddI {
                        dst: Reg(0),
                        a: Reg(0),
                        b: Reg(1),
                    },
                    Instr::Ret { src: Reg(0) },
                ],
                lines: vec![(0, 3), (2, 4)],
                locals: vec![Local {
                    name: "n".into(),
                    reg: 0,
                    ty: Type::Int,
                    from: 0,
                    to: 3,
                }],
            }],
            events: vec![EventDef::fault()],
            sites: 2,
            ..Module::default()
        }
    }

    #[test]
    fn the_debug_section_is_flagged_and_strip_leaves_it_out() {
        let m = sample();
        let bytes = encode(&m);
        assert_eq!(bytes[6], crate::encode::FLAG_DEBUG as u8);
        assert_eq!(decode(&bytes).unwrap().funcs[0].locals, m.funcs[0].locals);
        let mut stripped = m.clone();
        stripped.strip();
        let small = encode(&stripped);
        assert_eq!(small[6], 0, "no flag without locals");
        assert!(small.len() < bytes.len());
        let back = decode(&small).unwrap();
        assert!(back.funcs[0].locals.is_empty() && back.funcs[0].lines.is_empty());
        // A flag that promises a section the payload lacks is refused.
        let mut lying = small.clone();
        lying[6] = crate::encode::FLAG_DEBUG as u8;
        assert!(decode(&lying).is_err());
        // An unknown flag still is.
        let mut unknown = small;
        unknown[6] = 2;
        assert!(matches!(
            decode(&unknown).unwrap_err().kind,
            DecodeErrorKind::UnknownFlags(2)
        ));
    }

    #[test]
    fn round_trips() {
        let m = sample();
        assert_eq!(decode(&encode(&m)), Ok(m));
    }

    /// Issue 36's table fields: a map type with its pair record, an
    /// instanced behaviour, and a rule's policies, each kind of overflow.
    fn with_instances_and_maps(overflow: Overflow) -> Module {
        let mut m = sample();
        m.types = vec![
            crate::TypeDef::Record {
                name: "{string: int}".into(),
                fields: vec![("key".into(), Type::String), ("value".into(), Type::Int)],
            },
            crate::TypeDef::Map { pair: 0, cap: 7 },
        ];
        m.behaviours = vec![BehaviourDef {
            name: "Go".into(),
            params: vec![("m".into(), Type::Map(1))],
            uses: vec![],
            body: 0,
            hooks: Hooks::default(),
            instances: 5,
        }];
        m.rules = vec![RuleDef {
            level: 2,
            preempts: vec![],
            handlers: vec![HandlerDef {
                event: 0,
                parent: None,
                func: 0,
            }],
            parallel: 3,
            overflow,
        }];
        m
    }

    #[test]
    fn instances_policies_and_maps_round_trip() {
        for o in [Overflow::Drop, Overflow::Queue(64), Overflow::Latest] {
            let m = with_instances_and_maps(o);
            assert_eq!(decode(&encode(&m)), Ok(m));
        }
    }

    #[test]
    fn every_truncation_is_an_error_with_an_offset() {
        let bytes = encode(&sample());
        for n in 0..bytes.len() {
            let e = decode(&bytes[..n]).expect_err("truncated");
            assert!(e.offset <= n.max(16), "{n}: {e}");
        }
    }

    #[test]
    fn header_errors_name_their_rule() {
        let mut bytes = encode(&sample());
        bytes[4] = 9;
        assert!(matches!(
            decode(&bytes).unwrap_err().kind,
            DecodeErrorKind::UnsupportedVersion(9)
        ));
        let mut bytes = encode(&sample());
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        let e = decode(&bytes).unwrap_err();
        assert!(
            matches!(e.kind, DecodeErrorKind::ChecksumMismatch { .. }),
            "{e}"
        );
        assert_eq!(e.offset, 12);
        assert_eq!(
            decode(b"ELF\x7f and more bytes").unwrap_err().kind,
            DecodeErrorKind::BadMagic
        );
    }

    #[test]
    fn varints_reject_overlong_forms() {
        let mut r = Reader {
            bytes: &[0x80, 0x00],
            pos: 0,
            base: 0,
            limits: DecodeLimits::default(),
        };
        assert_eq!(r.uvar().unwrap_err().kind, DecodeErrorKind::BadVarint);
        let mut r = Reader {
            bytes: &[0xFF; 11],
            pos: 0,
            base: 0,
            limits: DecodeLimits::default(),
        };
        assert_eq!(r.uvar().unwrap_err().kind, DecodeErrorKind::BadVarint);
        let mut r = Reader {
            bytes: &[0xAC, 0x02],
            pos: 0,
            base: 0,
            limits: DecodeLimits::default(),
        };
        assert_eq!(r.uvar(), Ok(300));
    }

    #[test]
    fn embedder_limits_are_enforced() {
        let bytes = encode(&sample());
        let small = DecodeLimits {
            code: 2,
            ..DecodeLimits::default()
        };
        let e = decode_with(&bytes, &small).unwrap_err();
        assert!(
            matches!(
                e.kind,
                DecodeErrorKind::TooMany {
                    what: "instructions",
                    count: 3,
                    limit: 2
                }
            ),
            "{e}"
        );
        let tiny = DecodeLimits {
            module_bytes: 10,
            ..DecodeLimits::default()
        };
        assert!(matches!(
            decode_with(&bytes, &tiny).unwrap_err().kind,
            DecodeErrorKind::TooLarge { .. }
        ));
        let few = DecodeLimits {
            table: 2,
            ..DecodeLimits::default()
        };
        assert!(matches!(
            decode_with(&bytes, &few).unwrap_err().kind,
            DecodeErrorKind::TooMany {
                what: "constants",
                ..
            }
        ));
        assert!(decode_with(&bytes, &DecodeLimits::default()).is_ok());
    }

    #[test]
    fn a_lying_count_cannot_allocate() {
        // A payload claiming 2^40 constants.
        let mut payload = vec![0u8, 0u8, 0u8]; // empty source name, no files, no types
        payload.extend_from_slice(&[0x80, 0x80, 0x80, 0x80, 0x80, 0x20]);
        let mut bytes = b"RPLC".to_vec();
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&0u16.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        bytes.extend_from_slice(&crate::crc::crc32(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        let e = decode(&bytes).unwrap_err();
        assert!(
            matches!(
                e.kind,
                DecodeErrorKind::TooMany {
                    what: "constants",
                    ..
                }
            ),
            "{e}"
        );
    }

    /// A reader over `bytes`, as if they started at file offset 100.
    fn reader(bytes: &[u8]) -> Reader<'_> {
        Reader {
            bytes,
            pos: 0,
            base: 100,
            limits: DecodeLimits::default(),
        }
    }

    fn kind_at<T: core::fmt::Debug>(r: R<T>) -> (usize, DecodeErrorKind) {
        let e = r.expect_err("an error");
        (e.offset, e.kind)
    }

    /// Every reader error names the offset of the field that is wrong (not
    /// of the byte after it) and exactly what was expected.
    #[test]
    fn reader_errors_point_at_the_field() {
        use DecodeErrorKind::*;
        // take: how many bytes are missing.
        let mut r = reader(&[1, 2, 3]);
        assert_eq!(r.take(2).map(<[u8]>::to_vec), Ok(vec![1, 2]));
        assert_eq!(kind_at(r.take(4)), (102, Truncated { needed: 3 }));
        // uvar: ten bytes at most, the tenth 0 or 1, no over-long forms.
        let max = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x01];
        assert_eq!(reader(&max).uvar(), Ok(u64::MAX));
        let mut two = max;
        two[9] = 0x02;
        assert_eq!(kind_at(reader(&two).uvar()), (100, BadVarint));
        assert_eq!(kind_at(reader(&[0x80, 0x00]).uvar()), (100, BadVarint));
        assert_eq!(kind_at(reader(&[0x80; 11]).uvar()), (100, BadVarint));
        assert_eq!(reader(&[0x7F]).uvar(), Ok(127));
        assert_eq!(reader(&[0x80, 0x01]).uvar(), Ok(128));
        // index: up to the limit, inclusive; past it, the offset of the index.
        let mut r = reader(&[7, 5, 6]);
        assert_eq!(r.u8(), Ok(7));
        assert_eq!(r.index("thing", 5), Ok(5));
        assert_eq!(
            kind_at(r.index("thing", 5)),
            (
                102,
                TooMany {
                    what: "thing",
                    count: 6,
                    limit: 5
                }
            )
        );
        // count: bounded by the limit, and by the bytes left for its items.
        let mut r = reader(&[3, 0, 0, 0, 0, 0, 0]);
        assert_eq!(r.count("items", 3, 2), Ok(3));
        let mut r = reader(&[4, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            kind_at(r.count("items", 4, 2)),
            (101, Truncated { needed: 2 })
        );
        let mut r = reader(&[9, 0]);
        assert_eq!(
            kind_at(r.count("items", 8, 1)),
            (
                100,
                TooMany {
                    what: "items",
                    count: 9,
                    limit: 8
                }
            )
        );
        // Tags: the offset of the tag byte itself.
        let mut r = reader(&[1, 2]);
        assert_eq!(r.bool("flag"), Ok(true));
        assert_eq!(
            kind_at(r.bool("flag")),
            (
                101,
                BadTag {
                    what: "flag",
                    tag: 2
                }
            )
        );
        let mut r = reader(&[5, 10]);
        assert_eq!(r.ty(), Ok(Type::Duration));
        assert_eq!(
            kind_at(r.ty()),
            (
                101,
                BadTag {
                    what: "type",
                    tag: 10
                }
            )
        );
        let mut r = reader(&[5, 6]);
        assert_eq!(r.func_kind(), Ok(FuncKind::Handler));
        assert_eq!(
            kind_at(r.func_kind()),
            (
                101,
                BadTag {
                    what: "function kind",
                    tag: 6
                }
            )
        );
        let mut r = reader(&[0, 3, 4]);
        assert_eq!(r.konst(), Ok(Const::Int(-2)));
        assert_eq!(
            kind_at(r.konst()),
            (
                102,
                BadTag {
                    what: "constant",
                    tag: 4
                }
            )
        );
        // An aggregate constant nested past the limit.
        let deep: Vec<u8> = core::iter::repeat_n([3u8, 0, 1], MAX_NESTING + 1)
            .flatten()
            .collect();
        let mut r = reader(&deep);
        assert!(matches!(
            r.konst(),
            Err(DecodeError {
                kind: TooMany {
                    what: "levels of nested constants",
                    ..
                },
                ..
            })
        ));
        // opt: 0 is none, n + 1 is Some(n), up to u32::MAX.
        let mut r = reader(&[0, 1, 0xFF, 0xFF, 0xFF, 0xFF, 0x0F]);
        assert_eq!(r.opt("x"), Ok(None));
        assert_eq!(r.opt("x"), Ok(Some(0)));
        assert_eq!(r.opt("x"), Ok(Some(u32::MAX - 1)));
        let mut r = reader(&[0x80, 0x80, 0x80, 0x80, 0x20]);
        assert_eq!(
            kind_at(r.opt("x")),
            (
                100,
                TooMany {
                    what: "x",
                    count: 1 << 33,
                    limit: u32::MAX as usize + 1
                }
            )
        );
        // str: UTF-8 errors point at the string's bytes.
        let mut r = reader(&[2, 0xC3, 0x28]);
        assert_eq!(kind_at(r.str()), (101, BadUtf8));
    }

    /// The header checks, on the edges: the size limit is inclusive, a
    /// prefix of the magic is a truncation, anything else is not RPL.
    #[test]
    fn header_errors_on_the_edges() {
        use DecodeErrorKind::*;
        let bytes = encode(&sample());
        let at = |b: &[u8]| {
            let e = decode(b).expect_err("an error");
            (e.offset, e.kind)
        };
        assert_eq!(at(b""), (0, Truncated { needed: 16 }));
        assert_eq!(at(b"R"), (1, Truncated { needed: 15 }));
        assert_eq!(at(b"RPL"), (3, Truncated { needed: 13 }));
        assert_eq!(at(b"X"), (0, BadMagic));
        assert_eq!(at(b"RPX"), (0, BadMagic));
        assert_eq!(at(&bytes[..15]), (15, Truncated { needed: 1 }));
        // Sixteen bytes: a whole header with an empty payload, which the
        // length field then contradicts.
        assert!(matches!(at(&bytes[..16]), (8, LengthMismatch { .. })));
        let exact = DecodeLimits {
            module_bytes: bytes.len(),
            ..DecodeLimits::default()
        };
        assert!(decode_with(&bytes, &exact).is_ok());
        let under = DecodeLimits {
            module_bytes: bytes.len() - 1,
            ..DecodeLimits::default()
        };
        assert_eq!(
            decode_with(&bytes, &under).map_err(|e| e.kind),
            Err(TooLarge { size: bytes.len() })
        );
        let e = decode(b"RPX").expect_err("bad magic");
        assert_eq!(
            e.to_string(),
            "offset 0: not an RPL module (the file must start with `RPLC`)"
        );
        let e = decode(&bytes[..15]).expect_err("short");
        assert_eq!(
            e.to_string(),
            "offset 15: truncated: 1 more byte(s) expected"
        );
    }

    /// An unknown event-source tag is reported at the tag byte itself.
    #[test]
    fn a_bad_event_source_tag_points_at_the_tag() {
        let none = encode(&sample());
        let mut at = sample();
        at.events[0].source = EventSource::At { time_us: 0 };
        let with_at = encode(&at);
        // The first payload byte that differs is the source tag (3 vs 2).
        let i = (16..none.len())
            .find(|&i| none[i] != with_at[i])
            .expect("the encodings differ");
        assert_eq!((none[i], with_at[i]), (3, 2));
        let mut bad = none.clone();
        bad[i] = 9;
        let sum = crate::crc::crc32(&bad[16..]);
        bad[12..16].copy_from_slice(&sum.to_le_bytes());
        let e = decode(&bad).expect_err("bad tag");
        assert_eq!(
            (e.offset, e.kind),
            (
                i,
                DecodeErrorKind::BadTag {
                    what: "event source",
                    tag: 9
                }
            )
        );
    }
}
