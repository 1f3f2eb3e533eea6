//! What an instruction's work on an aggregate costs, in fuel, past the one
//! unit every instruction costs. One home for the rule, which the VM
//! charges and the static bound ([`crate::bound`]) counts:
//!
//! - comparing two aggregates (`EqA`, `NeA`) costs one unit per pair of
//!   values visited (a pair that shares one allocation is one visit);
//! - formatting one (`ToStr`) costs [`TEXT_UNITS`] units per value
//!   written;
//! - copying one before a write (`SetField`, `SetIndex`, `Push`, `Pop`,
//!   `PushG`, `PopG`, `Insert`, `Remove`, `SwapRemove` on a shared
//!   aggregate) costs one unit per item copied;
//! - moving a list's elements (`Insert`, `Remove`) costs one unit per
//!   element moved, and emptying one (`Clear`) one per element dropped;
//! - finding an element (`Find`) costs what comparing it with each
//!   element up to the first equal one visits, as `EqA` counts;
//! - the least or greatest element (`Min`, `Max`) costs one unit per
//!   element, and sorting (`Sort`, `SortBy`) [`sort_units`] of its length;
//! - a slice (`Slice`) costs one unit per element it copies.
//!
//! The static bound takes, for each instruction, the most its operand's
//! type allows: the deep weight of a compare or a format, the shallow size
//! of a copy. The type of an operand register comes from a
//! flow-insensitive pass over the function ([`RegTypes`]): every aggregate
//! type any instruction writes to the register, and the dearest of them.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::{Instr, Reg};
use crate::module::{Const, Func, Module};
use crate::{Type, TypeDef};

/// Fuel per value a text (`ToStr`) writes: formatting a number costs about
/// eight instructions' time (BENCHMARKS.md, "Work on records and lists"),
/// so that a tick of texts takes about as long as a tick of arithmetic.
pub const TEXT_UNITS: u64 = 8;

/// Per type-table entry: `deep`, the most values a compare or a format of
/// it visits (itself, then its items', recursively; saturating), and
/// `shallow`, the most items a copy of it copies.
#[derive(Clone, Debug)]
pub struct Weights {
    deep: Vec<u64>,
    shallow: Vec<u64>,
    /// The dearest entry by each measure.
    max_deep: u64,
    max_shallow: u64,
}

impl Weights {
    /// The weights of every entry of `types`. A table that nests past the
    /// type-depth limit (the verifier refuses it) weighs `u64::MAX`.
    pub fn of(types: &[TypeDef]) -> Weights {
        let n = types.len();
        let mut deep: Vec<Option<u64>> = vec![None; n];
        let shallow = types
            .iter()
            .map(|d| match d {
                TypeDef::Record { fields, .. } => fields.len() as u64,
                TypeDef::List { cap, .. } | TypeDef::Map { cap, .. } => u64::from(*cap),
                TypeDef::Enum { .. } => 0,
            })
            .collect();
        for root in 0..n {
            // Depth-first, iteratively, children before parents.
            let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
            while let Some(&(t, depth)) = stack.last() {
                if deep[t].is_some() {
                    stack.pop();
                    continue;
                }
                let kids = children(&types[t]);
                let missing: Vec<usize> = kids
                    .iter()
                    .filter_map(|k| k.def().map(usize::from))
                    .filter(|&k| k < n && deep[k].is_none())
                    .collect();
                if missing.is_empty() || depth > crate::limits::MAX_TYPE_DEPTH + 1 {
                    let w = |ty: &Type| match ty.def().map(usize::from) {
                        Some(k) if ty.is_aggregate() => {
                            deep.get(k).copied().flatten().unwrap_or(u64::MAX)
                        }
                        _ => 1,
                    };
                    let v = match &types[t] {
                        TypeDef::Record { fields, .. } => fields
                            .iter()
                            .fold(1u64, |acc, (_, ty)| acc.saturating_add(w(ty))),
                        TypeDef::List { elem, cap } => {
                            1u64.saturating_add(u64::from(*cap).saturating_mul(w(elem)))
                        }
                        TypeDef::Map { pair, cap } => 1u64.saturating_add(
                            u64::from(*cap).saturating_mul(w(&Type::Record(*pair))),
                        ),
                        TypeDef::Enum { .. } => 1,
                    };
                    deep[t] = Some(v);
                    stack.pop();
                } else {
                    for k in missing {
                        stack.push((k, depth + 1));
                    }
                }
            }
        }
        let deep: Vec<u64> = deep.into_iter().map(|d| d.unwrap_or(u64::MAX)).collect();
        let shallow: Vec<u64> = shallow;
        Weights {
            max_deep: deep.iter().copied().max().unwrap_or(1),
            max_shallow: shallow.iter().copied().max().unwrap_or(0),
            deep,
            shallow,
        }
    }

    /// The deep weight of a value of type `t` (1 for a scalar).
    pub fn deep(&self, t: Type) -> u64 {
        match t {
            Type::Record(i) | Type::List(i) | Type::Map(i) => {
                self.deep.get(i as usize).copied().unwrap_or(u64::MAX)
            }
            _ => 1,
        }
    }

    /// The most items a copy of a value of type `t` copies (0 for a
    /// scalar).
    pub fn shallow(&self, t: Type) -> u64 {
        match t {
            Type::Record(i) | Type::List(i) | Type::Map(i) => {
                self.shallow.get(i as usize).copied().unwrap_or(u64::MAX)
            }
            _ => 0,
        }
    }
}

/// The aggregate types a type's values hold directly.
fn children(d: &TypeDef) -> Vec<Type> {
    match d {
        TypeDef::Record { fields, .. } => fields.iter().map(|(_, t)| *t).collect(),
        TypeDef::List { elem, .. } => vec![*elem],
        TypeDef::Map { pair, .. } => vec![Type::Record(*pair)],
        TypeDef::Enum { .. } => Vec::new(),
    }
}

/// For each register of one function, the aggregate types it may hold:
/// every type an instruction of the function writes to it, or its
/// parameter's. `None` for a function whose pass did not settle within
/// [`RegTypes::PASSES`] (then every register may hold any type).
pub struct RegTypes(Option<Vec<Vec<u16>>>);

impl RegTypes {
    /// The most passes over a function's code: types flow through moves
    /// and field reads, at most this many steps deep (beyond it, the
    /// answer is "any type", which is sound).
    pub const PASSES: usize = 64;

    /// The register types of function `f` of `m`.
    pub fn of(m: &Module, f: &Func) -> RegTypes {
        let mut sets: Vec<Vec<u16>> = vec![Vec::new(); 256];
        let add = |sets: &mut Vec<Vec<u16>>, r: Reg, t: Type| -> bool {
            let Some(i) = t.def() else { return false };
            if !t.is_aggregate() {
                return false;
            }
            let s = &mut sets[r.0 as usize];
            match s.binary_search(&i) {
                Ok(_) => false,
                Err(at) => {
                    s.insert(at, i);
                    true
                }
            }
        };
        for (i, t) in f.params.iter().enumerate().take(256) {
            add(&mut sets, Reg(i as u8), *t);
        }
        for _ in 0..Self::PASSES {
            let mut changed = false;
            for ins in &f.code {
                let writes: Vec<(Reg, Type)> = match *ins {
                    Instr::Move { dst, src } => sets[src.0 as usize]
                        .clone()
                        .into_iter()
                        .filter_map(|i| type_of(m, i).map(|t| (dst, t)))
                        .collect(),
                    Instr::LoadK { dst, k } => match m.consts.get(k.0 as usize) {
                        Some(Const::Agg(t, _)) => {
                            type_of(m, *t).map(|t| (dst, t)).into_iter().collect()
                        }
                        _ => Vec::new(),
                    },
                    Instr::GetGlobal { dst, g } => m
                        .globals
                        .get(g.0 as usize)
                        .map(|x| (dst, x.ty))
                        .into_iter()
                        .collect(),
                    Instr::GetSensor { dst, s } => m
                        .sensors
                        .get(s.0 as usize)
                        .map(|x| (dst, x.ty))
                        .into_iter()
                        .collect(),
                    Instr::MakeRecord { dst, t } | Instr::MakeList { dst, t } => {
                        type_of(m, t.0).map(|t| (dst, t)).into_iter().collect()
                    }
                    Instr::GetField { dst, a, i } => sets[a.0 as usize]
                        .iter()
                        .filter_map(|&t| match m.types.get(t as usize) {
                            Some(TypeDef::Record { fields, .. }) => {
                                fields.get(i.0 as usize).map(|f| (dst, f.1))
                            }
                            _ => None,
                        })
                        .collect(),
                    // Each field of the element, in its register.
                    Instr::Unpack { dst, a, .. } => sets[a.0 as usize]
                        .iter()
                        .filter_map(|&t| {
                            let (elem, _) = m.types.get(t as usize)?.items()?;
                            match m.types.get(elem.def()? as usize)? {
                                TypeDef::Record { fields, .. } => Some(fields),
                                _ => None,
                            }
                        })
                        .flat_map(|fields| {
                            fields.iter().enumerate().filter_map(move |(k, x)| {
                                Some((Reg(dst.0.checked_add(k as u8)?), x.1))
                            })
                        })
                        .collect(),
                    Instr::Index { dst, a, .. }
                    | Instr::Pop { dst, a }
                    | Instr::Min { dst, a }
                    | Instr::Max { dst, a }
                    | Instr::Remove { dst, a, .. }
                    | Instr::SwapRemove { dst, a, .. } => sets[a.0 as usize]
                        .iter()
                        .filter_map(|&t| {
                            let (elem, _) = m.types.get(t as usize)?.items()?;
                            Some((dst, elem))
                        })
                        .collect(),
                    // A map's value, by its pair record's second field.
                    Instr::MapGet { dst, a, .. } | Instr::MapGetOr { dst, a, .. } => sets
                        [a.0 as usize]
                        .iter()
                        .filter_map(|&t| match m.types.get(t as usize) {
                            Some(TypeDef::Map { pair, .. }) => {
                                crate::map_types(&m.types, *pair).map(|(_, v)| (dst, v))
                            }
                            _ => None,
                        })
                        .collect(),
                    Instr::Slice { dst, a, .. } => sets[a.0 as usize]
                        .iter()
                        .filter_map(|&t| type_of(m, t).map(|ty| (dst, ty)))
                        .collect(),
                    Instr::PopG { dst, g } => {
                        match m.globals.get(g.0 as usize).and_then(|x| x.ty.def()) {
                            Some(t) => match m.types.get(t as usize) {
                                Some(TypeDef::List { elem, .. }) => vec![(dst, *elem)],
                                _ => Vec::new(),
                            },
                            None => Vec::new(),
                        }
                    }
                    Instr::Call { f: callee, base } => m
                        .funcs
                        .get(callee.0 as usize)
                        .map(|c| (base, c.ret))
                        .into_iter()
                        .collect(),
                    Instr::CallNative { n, base } => m
                        .natives
                        .get(n.0 as usize)
                        .map(|c| (base, c.ret))
                        .into_iter()
                        .collect(),
                    Instr::CallExtern { x, base }
                    | Instr::CallAsync { x, base }
                    | Instr::CallAsyncWithin { x, base } => m
                        .externs
                        .get(x.0 as usize)
                        .map(|c| (base, c.ret))
                        .into_iter()
                        .collect(),
                    _ => Vec::new(),
                };
                for (r, t) in writes {
                    changed |= add(&mut sets, r, t);
                }
            }
            if !changed {
                return RegTypes(Some(sets));
            }
        }
        RegTypes(None)
    }

    /// The dearest of register `r`'s types by `weigh`, or `unsettled`
    /// (the dearest of the module's) when the pass did not settle.
    fn most(&self, r: Reg, m: &Module, weigh: impl Fn(Type) -> u64, unsettled: u64) -> u64 {
        match &self.0 {
            Some(sets) => sets[r.0 as usize]
                .iter()
                .filter_map(|&t| type_of(m, t))
                .map(weigh)
                .max()
                .unwrap_or(0),
            None => unsettled,
        }
    }
}

/// The type that names entry `i` of `m`'s type table.
fn type_of(m: &Module, i: u16) -> Option<Type> {
    m.types.get(i as usize).map(|d| d.as_type(i))
}

/// What sorting `n` elements costs: `n` times the bits of `n` (about the
/// comparisons a merge sort makes), fixed by the length alone so that the
/// charge does not depend on the order or on the sort's implementation.
pub fn sort_units(n: u64) -> u64 {
    n.saturating_mul(u64::from(u64::BITS - n.leading_zeros()))
}

/// What finding a key among `n` pairs costs: the steps of a binary
/// search, the bits of `n`.
pub fn search_units(n: u64) -> u64 {
    u64::from(u64::BITS - n.leading_zeros())
}

/// The most fuel instruction `ins` of a function may charge past its own
/// unit, by the types its operands may have (see the module doc).
pub fn extra(m: &Module, w: &Weights, regs: &RegTypes, ins: Instr) -> u64 {
    match ins {
        Instr::EqA { a, .. } | Instr::NeA { a, .. } | Instr::Find { a, .. } => {
            regs.most(a, m, |t| w.deep(t), w.max_deep)
        }
        Instr::ToStr { t, .. } => {
            type_of(m, t.0).map_or(0, |t| w.deep(t).saturating_mul(TEXT_UNITS))
        }
        Instr::SetField { a, .. }
        | Instr::SetIndex { a, .. }
        | Instr::Push { a, .. }
        | Instr::Pop { a, .. }
        | Instr::SwapRemove { a, .. }
        | Instr::Clear { a } => regs.most(a, m, |t| w.shallow(t), w.max_shallow),
        Instr::Min { a, .. } | Instr::Max { a, .. } => {
            regs.most(a, m, |t| w.shallow(t), w.max_shallow)
        }
        // A copy, then the sort's comparisons.
        Instr::Slice { a, .. } => regs.most(a, m, |t| w.shallow(t), w.max_shallow),
        Instr::Sort { a } | Instr::SortBy { a, .. } => regs.most(
            a,
            m,
            |t| w.shallow(t).saturating_add(sort_units(w.shallow(t))),
            w.max_shallow.saturating_add(sort_units(w.max_shallow)),
        ),
        // A copy and a move, each of at most the list's capacity.
        Instr::Insert { a, .. } | Instr::Remove { a, .. } => regs
            .most(a, m, |t| w.shallow(t), w.max_shallow)
            .saturating_mul(2),
        Instr::PushG { g, .. } | Instr::PopG { g, .. } => {
            m.globals.get(g.0 as usize).map_or(0, |x| w.shallow(x.ty))
        }
        // A map's search, over at most its capacity.
        Instr::MapGet { a, .. } | Instr::MapGetOr { a, .. } | Instr::MapHas { a, .. } => regs.most(
            a,
            m,
            |t| search_units(w.shallow(t)),
            search_units(w.max_shallow),
        ),
        // The search, a copy if shared, and the pairs moved.
        Instr::MapInsert { a, .. } | Instr::MapRemove { a, .. } => regs.most(
            a,
            m,
            |t| search_units(w.shallow(t)).saturating_add(w.shallow(t).saturating_mul(2)),
            search_units(w.max_shallow).saturating_add(w.max_shallow.saturating_mul(2)),
        ),
        _ => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list(elem: Type, cap: u16) -> TypeDef {
        TypeDef::List { elem, cap }
    }

    #[test]
    fn weights_count_every_value_a_deep_walk_visits() {
        let types = vec![
            list(Type::Int, 10),    // 0: 1 + 10
            list(Type::List(0), 3), // 1: 1 + 3 × 11
            TypeDef::Record {
                name: "P".into(),
                fields: vec![("a".into(), Type::Float), ("b".into(), Type::List(1))],
            }, // 2: 1 + 1 + 34
        ];
        let w = Weights::of(&types);
        assert_eq!(w.deep(Type::List(0)), 11);
        assert_eq!(w.deep(Type::List(1)), 34);
        assert_eq!(w.deep(Type::Record(2)), 36);
        assert_eq!(w.deep(Type::Int), 1);
        assert_eq!(w.shallow(Type::List(1)), 3);
        assert_eq!(w.shallow(Type::Record(2)), 2);
        // A nest too deep to count saturates rather than overflowing.
        let big = vec![
            list(Type::Int, 65535),
            list(Type::List(0), 65535),
            list(Type::List(1), 65535),
            list(Type::List(2), 65535),
            list(Type::List(3), 65535),
        ];
        assert_eq!(Weights::of(&big).deep(Type::List(4)), u64::MAX);
    }
}
