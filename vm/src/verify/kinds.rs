//! What each register holds, on every path (a dataflow over the control-flow
//! graph): every instruction reads the kinds it needs.
#[allow(unused_imports)]
use crate::prelude::*;

#[allow(unused_imports)]
use super::*;
use rpl_bytecode::flow;
use rpl_bytecode::instr::{Instr, RegKind};
use rpl_bytecode::{Type, TypeDef};

/// What a register holds, as far as the verifier knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum K {
    Int,
    Float,
    Str,
    /// A record or list of this type-table entry.
    Agg(u16),
    /// A bounded loop's trip counter: written only by `LoopInit`, read only
    /// by `LoopBack`, so that nothing else can make a loop run longer.
    Counter,
    /// Not written on every path, or different kinds on different paths.
    Bad,
}

/// The verifier's kind for a kind the instruction table names.
pub(super) fn reg_kind(k: RegKind) -> K {
    match k {
        RegKind::Int => K::Int,
        RegKind::Float => K::Float,
        RegKind::Str => K::Str,
        RegKind::Counter => K::Counter,
    }
}

pub(super) fn kind(t: Type) -> K {
    match t {
        Type::Int | Type::Bool | Type::Duration | Type::Enum(_) => K::Int,
        Type::Float => K::Float,
        Type::String => K::Str,
        Type::Record(i) | Type::List(i) | Type::Map(i) => K::Agg(i),
        Type::Unit => K::Bad,
    }
}

/// Dataflow over the control-flow graph: every register read holds the
/// kind the instruction needs, on every path.
/// What a frame's registers hold, as three one-hot bitsets (a register is
/// `Int`, `Float` or `Str` if its bit is set in that set, `Bad` if in none).
/// Meeting two paths is a bitwise AND, so a merge costs 12 words, not one
/// comparison per register.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Kinds {
    int: [u64; 4],
    float: [u64; 4],
    str: [u64; 4],
    agg: [u64; 4],
    counter: [u64; 4],
    /// For registers in `agg`: the type-table entry.
    agg_ty: [u16; 256],
}

impl Kinds {
    const BAD: Kinds = Kinds {
        int: [0; 4],
        float: [0; 4],
        str: [0; 4],
        agg: [0; 4],
        counter: [0; 4],
        agg_ty: [0; 256],
    };

    fn get(&self, r: u8) -> K {
        let (w, b) = ((r / 64) as usize, 1u64 << (r % 64));
        if self.int[w] & b != 0 {
            K::Int
        } else if self.float[w] & b != 0 {
            K::Float
        } else if self.str[w] & b != 0 {
            K::Str
        } else if self.agg[w] & b != 0 {
            K::Agg(self.agg_ty[r as usize])
        } else if self.counter[w] & b != 0 {
            K::Counter
        } else {
            K::Bad
        }
    }

    fn set(&mut self, r: u8, k: K) {
        let (w, b) = ((r / 64) as usize, 1u64 << (r % 64));
        self.int[w] &= !b;
        self.float[w] &= !b;
        self.str[w] &= !b;
        self.agg[w] &= !b;
        self.counter[w] &= !b;
        match k {
            K::Int => self.int[w] |= b,
            K::Float => self.float[w] |= b,
            K::Str => self.str[w] |= b,
            K::Agg(t) => {
                self.agg[w] |= b;
                self.agg_ty[r as usize] = t;
            }
            K::Counter => self.counter[w] |= b,
            K::Bad => {}
        }
    }

    /// Every register from `base` up becomes `Bad`.
    fn clobber_from(&mut self, base: u8) {
        for w in 0..4 {
            let lo = w as u32 * 64;
            let keep = match u32::from(base).checked_sub(lo) {
                None => 0,
                Some(n) if n >= 64 => u64::MAX,
                Some(n) => (1u64 << n) - 1,
            };
            self.int[w] &= keep;
            self.float[w] &= keep;
            self.str[w] &= keep;
            self.agg[w] &= keep;
            self.counter[w] &= keep;
        }
    }

    /// Meets `other` into `self`; whether anything changed.
    fn meet(&mut self, other: &Kinds) -> bool {
        let old = *self;
        for w in 0..4 {
            self.int[w] &= other.int[w];
            self.float[w] &= other.float[w];
            self.str[w] &= other.str[w];
            self.counter[w] &= other.counter[w];
            // An aggregate on both paths, of different types, is neither.
            let mut both = self.agg[w] & other.agg[w];
            let mut bits = both;
            while bits != 0 {
                let r = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if self.agg_ty[r] != other.agg_ty[r] {
                    both &= !(1u64 << (r % 64));
                }
            }
            self.agg[w] = both;
        }
        *self != old
    }
}

/// The operand-type dataflow (rule `OperandType`) over the function's basic
/// blocks, taken in reverse postorder so that straight-line code and
/// diamonds are walked once; only a loop's blocks are walked again, when
/// its back edge changes what their entry holds. Returns the instructions
/// walked.
pub(super) fn check_types(m: &Module, fi: u32, f: &Func) -> Result<u64, VerifyError> {
    use alloc::collections::BinaryHeap;
    use core::cmp::Reverse;
    let code = &f.code[..];
    let n = code.len();
    // Blocks start at 0, at every jump target, and after every jump or
    // terminator (the ranges, targets and tables were checked before).
    let mut leader = vec![false; n];
    leader[0] = true;
    for (pc, ins) in code.iter().enumerate() {
        for t in flow::jump_targets(code, pc) {
            leader[t as usize] = true;
        }
        if flow::ends_block(ins) && pc + 1 < n {
            leader[pc + 1] = true;
        }
    }
    let starts: Vec<usize> = (0..n).filter(|&pc| leader[pc]).collect();
    drop(leader);
    let block_at = |pc: usize| starts.partition_point(|&s| s <= pc) - 1;
    let end_of = |b: usize| starts.get(b + 1).copied().unwrap_or(n);
    let succs = |b: usize| {
        let last = end_of(b) - 1;
        let ins = code[last];
        let fall = (!ins.is_terminator() && last + 1 < n).then_some(b + 1);
        let jumps = flow::jump_targets(code, last).map(|t| block_at(t as usize));
        fall.into_iter().chain(jumps)
    };
    // Reverse postorder by an iterative depth-first walk.
    let nb = starts.len();
    let mut order = vec![u32::MAX; nb];
    let mut post = Vec::with_capacity(nb);
    let mut seen = vec![false; nb];
    let mut stack: Vec<(usize, bool)> = vec![(0, false)];
    while let Some((b, done)) = stack.pop() {
        if done {
            post.push(b);
            continue;
        }
        if seen[b] {
            continue;
        }
        seen[b] = true;
        stack.push((b, true));
        for t in succs(b) {
            if !seen[t] {
                stack.push((t, false));
            }
        }
    }
    for (i, &b) in post.iter().rev().enumerate() {
        order[b] = i as u32;
    }
    let by_order: Vec<usize> = post.iter().rev().copied().collect();

    let mut entry = Kinds::BAD;
    for (i, t) in f.params.iter().enumerate() {
        entry.set(i as u8, kind(*t));
    }
    let mut states: Vec<Option<Kinds>> = vec![None; nb];
    states[0] = Some(entry);
    let mut queued = vec![false; nb];
    let mut work = BinaryHeap::from([Reverse(0u32)]);
    queued[0] = true;
    let mut steps = 0u64;
    while let Some(Reverse(o)) = work.pop() {
        let b = by_order[o as usize];
        queued[b] = false;
        let Some(mut s) = states[b] else {
            continue;
        };
        for pc in starts[b]..end_of(b) {
            steps += 1;
            transfer(m, fi, f, pc, &mut s)?;
        }
        for t in succs(b) {
            let changed = match &mut states[t] {
                slot @ None => {
                    *slot = Some(s);
                    true
                }
                Some(old) => old.meet(&s),
            };
            if changed && !queued[t] {
                queued[t] = true;
                work.push(Reverse(order[t]));
            }
        }
    }
    Ok(steps)
}

/// What instruction `pc` needs of the registers and does to them.
pub(super) fn transfer(
    m: &Module,
    fi: u32,
    f: &Func,
    pc: usize,
    s: &mut Kinds,
) -> Result<(), VerifyError> {
    let ins = f.code[pc];
    let at = |detail: String| err(Rule::OperandType, Some(fi), Some(pc as u32), detail);
    let need = |s: &Kinds, r: u8, k: K| -> Result<(), VerifyError> {
        if s.get(r) == k && k != K::Bad {
            Ok(())
        } else {
            Err(at(format!(
                "{} reads r{r} as {k:?} but it holds {:?}",
                ins.name(),
                s.get(r)
            )))
        }
    };
    let need_window = |s: &Kinds, base: u8, types: &[Type]| -> Result<(), VerifyError> {
        for (i, t) in types.iter().enumerate() {
            need(s, base + i as u8, kind(*t))?;
        }
        Ok(())
    };
    // The field type of the record in `r`, and the element type of the
    // list in `r`.
    let field = |s: &Kinds, r: u8, i: u8| -> Result<Type, VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize) {
                Some(TypeDef::Record { fields, .. }) if (i as usize) < fields.len() => {
                    Ok(fields[i as usize].1)
                }
                _ => Err(at(format!(
                    "{} reads field {i} of r{r}, a t{t}",
                    ins.name()
                ))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a record but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    let elem = |s: &Kinds, r: u8| -> Result<Type, VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize) {
                Some(TypeDef::List { elem, .. }) => Ok(*elem),
                _ => Err(at(format!("{} reads r{r}, a t{t}, as a list", ins.name()))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a list but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    // What reading by position sees: a list's elements, or a map's pairs
    // (`Index`, `Len`, `Clear`; nothing that writes by position).
    let items = |s: &Kinds, r: u8| -> Result<Type, VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize).and_then(TypeDef::items) {
                Some((e, _)) => Ok(e),
                None => Err(at(format!("{} reads r{r}, a t{t}, as a list", ins.name()))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a list but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    // A map's key and value types.
    let pairs = |s: &Kinds, r: u8| -> Result<(Type, Type), VerifyError> {
        match s.get(r) {
            K::Agg(t) => match m.types.get(t as usize) {
                Some(TypeDef::Map { pair, .. }) => rpl_bytecode::map_types(&m.types, *pair)
                    .ok_or_else(|| at(format!("{} reads r{r}, a t{t} without pairs", ins.name()))),
                _ => Err(at(format!("{} reads r{r}, a t{t}, as a map", ins.name()))),
            },
            k => Err(at(format!(
                "{} reads r{r} as a map but it holds {k:?}",
                ins.name()
            ))),
        }
    };
    // Most instructions read and write fixed kinds, as the table says.
    if let Some(sig) = ins.signature() {
        for &(r, k) in &sig.reads[..sig.n as usize] {
            need(s, r, reg_kind(k))?;
        }
        if let Some((r, k)) = sig.write {
            s.set(r, reg_kind(k));
        }
        return Ok(());
    }
    // The rest: their kinds come from the module's tables.
    use Instr::*;
    match ins {
        Move { dst, src } => {
            if s.get(src.0) == K::Bad {
                return Err(at(format!("Move reads r{} before it is written", src.0)));
            }
            // A trip counter cannot be copied: a copy written back would
            // reset it.
            let k = match s.get(src.0) {
                K::Counter => K::Bad,
                k => k,
            };
            s.set(dst.0, k);
        }
        LoadK { dst, k } => {
            let k = match m.consts[k.0 as usize] {
                Const::Int(_) => K::Int,
                Const::Float(_) => K::Float,
                Const::Str(_) => K::Str,
                Const::Agg(t, _) => K::Agg(t),
            };
            s.set(dst.0, k);
        }
        GetGlobal { dst, g } => s.set(dst.0, kind(m.globals[g.0 as usize].ty)),
        SetGlobal { src, g } => need(s, src.0, kind(m.globals[g.0 as usize].ty))?,
        GetSensor { dst, s: x } => s.set(dst.0, kind(m.sensors[x.0 as usize].ty)),
        MakeRecord { dst, t } => {
            let Some(TypeDef::Record { fields, .. }) = m.types.get(t.0 as usize) else {
                return Err(at(format!("MakeRecord of t{}, not a record", t.0)));
            };
            if dst.0 as usize + fields.len() > f.regs as usize {
                return Err(err(
                    Rule::FrameSize,
                    Some(fi),
                    Some(pc as u32),
                    "MakeRecord: fields run past the frame",
                ));
            }
            let types: Vec<Type> = fields.iter().map(|x| x.1).collect();
            need_window(s, dst.0, &types)?;
            s.set(dst.0, K::Agg(t.0));
        }
        MakeList { dst, t } => {
            if !matches!(
                m.types.get(t.0 as usize),
                Some(TypeDef::List { .. } | TypeDef::Map { .. })
            ) {
                return Err(at(format!("MakeList of t{}, not a list or a map", t.0)));
            }
            s.set(dst.0, K::Agg(t.0));
        }
        GetField { dst, a, i } => {
            let t = field(s, a.0, i.0)?;
            s.set(dst.0, kind(t));
        }
        SetField { a, i, src } => {
            let t = field(s, a.0, i.0)?;
            need(s, src.0, kind(t))?;
        }
        Index { dst, a, i } => {
            let t = items(s, a.0)?;
            need(s, i.0, K::Int)?;
            s.set(dst.0, kind(t));
        }
        Unpack { dst, a, i } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            let Some(TypeDef::Record { fields, .. }) =
                t.def().and_then(|d| m.types.get(d as usize))
            else {
                return Err(at(format!(
                    "Unpack of r{}, a list of {t}, not of records",
                    a.0
                )));
            };
            let n = fields.len();
            // The fields fit the frame, and the list is not among them (it
            // is read while they are written).
            if dst.0 as usize + n > f.regs as usize {
                return Err(err(
                    Rule::FrameSize,
                    Some(fi),
                    Some(pc as u32),
                    "Unpack: fields run past the frame",
                ));
            }
            if (dst.0 as usize..dst.0 as usize + n).contains(&(a.0 as usize)) {
                return Err(at(format!("Unpack writes its list r{} with a field", a.0)));
            }
            for (k, x) in fields.iter().enumerate() {
                s.set(dst.0 + k as u8, kind(x.1));
            }
        }
        Pop { dst, a } => {
            let t = elem(s, a.0)?;
            s.set(dst.0, kind(t));
        }
        SetIndex { a, i, src } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            need(s, src.0, kind(t))?;
        }
        Push { a, src } => {
            let t = elem(s, a.0)?;
            need(s, src.0, kind(t))?;
        }
        Insert { a, i, src } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            need(s, src.0, kind(t))?;
        }
        Remove { dst, a, i } | SwapRemove { dst, a, i } => {
            let t = elem(s, a.0)?;
            need(s, i.0, K::Int)?;
            s.set(dst.0, kind(t));
        }
        Clear { a } => {
            items(s, a.0)?;
        }
        MapGet { dst, a, k } | MapGetOr { dst, a, k } => {
            let (kt, vt) = pairs(s, a.0)?;
            need(s, k.0, kind(kt))?;
            // `get_or`'s default is in `dst` already.
            if matches!(ins, MapGetOr { .. }) {
                need(s, dst.0, kind(vt))?;
            }
            s.set(dst.0, kind(vt));
        }
        MapHas { dst, a, k } | MapRemove { dst, a, k } => {
            let (kt, _) = pairs(s, a.0)?;
            need(s, k.0, kind(kt))?;
            s.set(dst.0, K::Int);
        }
        MapInsert { a, k, v } => {
            let (kt, vt) = pairs(s, a.0)?;
            need(s, k.0, kind(kt))?;
            need(s, v.0, kind(vt))?;
        }
        Min { dst, a } | Max { dst, a } => {
            let t = elem(s, a.0)?;
            if matches!(kind(t), K::Agg(_) | K::Bad) {
                return Err(at(format!(
                    "{} of a list of {t:?}, which has no order",
                    ins.name()
                )));
            }
            s.set(dst.0, kind(t));
        }
        SortBy { a, i } => {
            let t = elem(s, a.0)?;
            let key = match t.def().and_then(|d| m.types.get(d as usize)) {
                Some(TypeDef::Record { fields, .. }) if matches!(t, Type::Record(_)) => {
                    fields.get(i.0 as usize).map(|f| f.1)
                }
                _ => None,
            };
            if key.is_none_or(|k| matches!(kind(k), K::Agg(_) | K::Bad)) {
                return Err(at(format!(
                    "SortBy of a list of {t:?} by field {}, which has no order",
                    i.0
                )));
            }
        }
        Slice { dst, a, i } => {
            elem(s, a.0)?;
            if i.0 as usize + 1 >= f.regs as usize {
                return Err(err(
                    Rule::FrameSize,
                    Some(fi),
                    Some(pc as u32),
                    "Slice: its bounds run past the frame",
                ));
            }
            need(s, i.0, K::Int)?;
            need(s, i.0 + 1, K::Int)?;
            s.set(dst.0, s.get(a.0));
        }
        Sort { a } => {
            let t = elem(s, a.0)?;
            if matches!(kind(t), K::Agg(_) | K::Bad) {
                return Err(at(format!("Sort of a list of {t:?}, which has no order")));
            }
        }
        Find { dst, a, src } => {
            let t = elem(s, a.0)?;
            need(s, src.0, kind(t))?;
            s.set(dst.0, K::Int);
        }
        PushG { g, src } | PopG { dst: src, g } => {
            let gty = m.globals[g.0 as usize].ty;
            let t = match gty.def().and_then(|i| m.types.get(i as usize)) {
                Some(TypeDef::List { elem, .. }) if matches!(gty, Type::List(_)) => *elem,
                _ => {
                    return Err(at(format!(
                        "{} works on global {}, which is not a list",
                        ins.name(),
                        g.0
                    )))
                }
            };
            if matches!(ins, PushG { .. }) {
                need(s, src.0, kind(t))?;
            } else {
                s.set(src.0, kind(t));
            }
        }
        Len { dst, a } => {
            items(s, a.0)?;
            s.set(dst.0, K::Int);
        }
        EqA { dst, a, b } | NeA { dst, a, b } => {
            match (s.get(a.0), s.get(b.0)) {
                (K::Agg(x), K::Agg(y)) if x == y => {}
                (x, y) => return Err(at(format!("{} compares {x:?} with {y:?}", ins.name()))),
            }
            s.set(dst.0, K::Int);
        }
        ToStr { dst, t } => {
            let Some(d) = m.types.get(t.0 as usize) else {
                return Err(at(format!("ToStr of t{}", t.0)));
            };
            need(s, dst.0, kind(d.as_type(t.0)))?;
            s.set(dst.0, K::Str);
        }
        Ret { src } => {
            if f.ret == Type::Unit {
                return Err(at(
                    "Ret with a value in a function that returns nothing".into()
                ));
            }
            need(s, src.0, kind(f.ret))?;
        }
        Call { f: c, base } => {
            let callee = &m.funcs[c.0 as usize];
            if !matches!(callee.kind, FuncKind::Plain { .. }) {
                return Err(err(
                    Rule::Placement,
                    Some(fi),
                    Some(pc as u32),
                    "Call of a function that is not a plain function",
                ));
            }
            need_window(s, base.0, &callee.params)?;
            // The callee's frame overwrites everything from `base` up.
            s.clobber_from(base.0);
            if callee.ret != Type::Unit {
                s.set(base.0, kind(callee.ret));
            }
        }
        CallNative { n, base } => {
            let imp = &m.natives[n.0 as usize];
            need_window(s, base.0, &imp.params)?;
            if imp.ret != Type::Unit {
                s.set(base.0, kind(imp.ret));
            }
        }
        CallAsyncWithin { x, base } => {
            let def = &m.externs[x.0 as usize];
            if !def.is_async {
                return Err(err(
                    Rule::Placement,
                    Some(fi),
                    Some(pc as u32),
                    "CallAsyncWithin of a sync extern",
                ));
            }
            need_window(s, base.0, &def.params)?;
            let flag = base.0 + def.params.len().max(1) as u8;
            need(s, flag, K::Int)?;
            if def.ret != Type::Unit {
                s.set(base.0, kind(def.ret));
            }
            s.set(flag, K::Int);
        }
        CallExtern { x, base } | CallAsync { x, base } => {
            let def = &m.externs[x.0 as usize];
            need_window(s, base.0, &def.params)?;
            if def.ret != Type::Unit {
                s.set(base.0, kind(def.ret));
            }
        }
        Log { base, count } => {
            for i in 0..count.0 {
                need(s, base.0 + i, K::Str)?;
            }
        }
        ConcatN { dst, base, count } => {
            for i in 0..count.0 {
                need(s, base.0 + i, K::Str)?;
            }
            s.set(dst.0, K::Str);
        }
        Emit { e, base } | Fire { e, base } => {
            let types: Vec<Type> = m.events[e.0 as usize].outputs.iter().map(|o| o.1).collect();
            need_window(s, base.0, &types)?;
        }
        Join { b, base } | Restart { b, base } => {
            let types: Vec<Type> = m.behaviours[b.0 as usize]
                .params
                .iter()
                .map(|p| p.1)
                .collect();
            need_window(s, base.0, &types)?;
        }
        JoinAt { b, base } | RestartAt { b, base } => {
            let types: Vec<Type> = m.behaviours[b.0 as usize]
                .params
                .iter()
                .map(|p| p.1)
                .chain([Type::Int])
                .collect();
            need_window(s, base.0, &types)?;
        }
        // A fixed signature returned above; an instruction without one
        // and without a rule here would be a table the verifier does not
        // know: refuse it rather than let it pass unchecked.
        _ => return Err(at(format!("{} has no type rule", ins.name()))),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{transfer, Kinds, K};
    #[allow(unused_imports)]
    use crate::prelude::*;
    use rpl_bytecode::instr::{Instr, SigInfo, OPS};
    use rpl_bytecode::module::*;
    use rpl_bytecode::Type;

    /// Every row the table marks `custom` has a rule in `transfer`: with
    /// one entry in each table, its all-zero form may be refused for its
    /// operands' kinds, but never for want of a rule.
    #[test]
    fn every_custom_row_has_a_type_rule() {
        let func = Func {
            name: "f".into(),
            kind: FuncKind::Behaviour,
            params: vec![],
            ret: Type::Int,
            regs: 8,
            bound: 0,
            code: vec![],
            lines: vec![],
            locals: vec![],
        };
        let m = Module {
            types: vec![rpl_bytecode::TypeDef::Record {
                name: "P".into(),
                fields: vec![("x".into(), Type::Int)],
            }],
            consts: vec![Const::Int(1)],
            funcs: vec![func.clone()],
            natives: vec![NativeImport {
                name: "n".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                variadic: false,
            }],
            externs: vec![ExternDef {
                name: "x".into(),
                params: vec![Type::Int],
                ret: Type::Int,
                is_async: true,
            }],
            sensors: vec![SensorDef {
                name: "s".into(),
                ty: Type::Int,
            }],
            globals: vec![GlobalDef {
                name: "g".into(),
                ty: Type::Int,
                init: Const::Int(0),
            }],
            events: vec![EventDef {
                name: "E".into(),
                outputs: vec![("v".into(), Type::Int)],
                source: EventSource::None,
            }],
            behaviours: vec![BehaviourDef {
                name: "B".into(),
                params: vec![("v".into(), Type::Int)],
                uses: vec![],
                body: 0,
                hooks: Hooks::default(),
                instances: 2,
            }],
            ..Module::default()
        };
        let mut custom = 0;
        for op in OPS.iter().filter(|op| op.sig == SigInfo::Custom) {
            custom += 1;
            let ins = Instr::decode(op.code as u32).expect("the all-zero form decodes");
            let mut f = func.clone();
            f.code = vec![ins];
            let mut s = Kinds::BAD;
            for r in 0..8 {
                s.set(r, K::Int);
            }
            if let Err(e) = transfer(&m, 0, &f, 0, &mut s) {
                assert!(!e.detail.contains("no type rule"), "{}: {e}", op.name);
            }
        }
        assert!(custom > 20, "{custom} custom rows");
    }

    #[test]
    fn kinds_set_get_meet_and_clobber() {
        let mut a = Kinds::BAD;
        for r in 0..=255u8 {
            a.set(r, [K::Int, K::Float, K::Str][r as usize % 3]);
        }
        for r in 0..=255u8 {
            assert_eq!(a.get(r), [K::Int, K::Float, K::Str][r as usize % 3]);
        }
        let mut b = a;
        b.set(64, K::Str);
        assert!(!b.clone().meet(&b), "meeting itself changes nothing");
        assert!(b.meet(&a), "r64 differs");
        assert_eq!(b.get(64), K::Bad);
        assert_eq!(b.get(63), a.get(63));
        for base in [0u8, 1, 63, 64, 65, 128, 255] {
            let mut c = a;
            c.clobber_from(base);
            for r in 0..=255u8 {
                let want = if r >= base { K::Bad } else { a.get(r) };
                assert_eq!(c.get(r), want, "base {base} r{r}");
            }
        }
    }
}
