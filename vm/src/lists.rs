//! The list methods past `len`, `push` and `pop` (spec/semantics.md §1,
//! "The other methods of a list"): out of the interpreter's hot loop, and
//! out of its `cold` function too, whose size each entry pays for. Each
//! charges its work before it changes anything (`rpl_bytecode::work`), so
//! that a yield leaves the list as it was.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::fault::FaultKind;
use crate::interp::{spend, Cold};
use rpl_bytecode::instr::Instr;
use rpl_bytecode::value::{self, StrMeter};
use rpl_bytecode::Value;

/// Runs list method `ins` on the frame `fr`, spending from `left` (its
/// thread is given at most `most` at once; new objects are charged to
/// `meter`).
pub(crate) fn method(
    meter: &StrMeter,
    most: u64,
    fr: &mut [Value],
    ins: Instr,
    left: &mut u64,
) -> Result<(), Cold> {
    let reg = |r: rpl_bytecode::instr::Reg| r.0 as usize;
    let int = |v: &Value| match v {
        Value::Int(x) => Ok(*x),
        _ => Err(FaultKind::TypeConfusion),
    };
    match ins {
        Instr::Insert { a, i, src } => {
            let k = int(&fr[reg(i)])?;
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let (len, cap) = (x.items().len(), x.cap());
            if len >= cap as usize {
                return Err(FaultKind::InsertFull { cap }.into());
            }
            let Some(at) = usize::try_from(k).ok().filter(|&at| at <= len) else {
                return Err(FaultKind::IndexOutOfRange { index: k, len }.into());
            };
            let v = fr[reg(src)].clone();
            moved(&mut fr[reg(a)], meter, most, left, len - at)?.insert(at, v);
        }
        Instr::Remove { dst, a, i } | Instr::SwapRemove { dst, a, i } => {
            let k = int(&fr[reg(i)])?;
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let len = x.items().len();
            let Some(at) = usize::try_from(k).ok().filter(|&at| at < len) else {
                return Err(FaultKind::IndexOutOfRange { index: k, len }.into());
            };
            let swap = matches!(ins, Instr::SwapRemove { .. });
            let shifted = if swap { 0 } else { len - 1 - at };
            let it = moved(&mut fr[reg(a)], meter, most, left, shifted)?;
            fr[reg(dst)] = if swap {
                it.swap_remove(at)
            } else {
                it.remove(at)
            };
        }
        Instr::Clear { a } => {
            let Value::Agg(x) = &mut fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            if x.copy_cost() > 0 {
                // Shared: the others keep the elements; this one is new.
                *x = meter
                    .make_agg(Vec::new(), x.cap())
                    .ok_or(FaultKind::MemoryLimit)?;
            } else {
                spend(most, left, x.items().len() as u64)?;
                x.make_mut(meter).ok_or(FaultKind::MemoryLimit)?.clear();
            }
        }
        Instr::Find { dst, a, src } => {
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            // Compared within the most the thread is ever given, then
            // charged what it visited (`rpl_bytecode::work`).
            let given = most.max(*left);
            let mut w = given;
            let mut found = -1;
            for (n, item) in x.items().iter().enumerate() {
                if value::eq_within(item, &fr[reg(src)], &mut w)
                    .ok_or(FaultKind::WorkLimit { most: given })?
                {
                    found = n as i64;
                    break;
                }
            }
            spend(most, left, given - w)?;
            fr[reg(dst)] = Value::Int(found);
        }
        Instr::Min { dst, a } | Instr::Max { dst, a } => {
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let items = ordered(x.items())?;
            let Some(first) = items.first() else {
                return Err(FaultKind::MinMaxEmpty.into());
            };
            spend(most, left, items.len() as u64)?;
            // The first of the least (or greatest): a later one replaces
            // it only when strictly beyond it.
            let beyond = if matches!(ins, Instr::Min { .. }) {
                core::cmp::Ordering::Less
            } else {
                core::cmp::Ordering::Greater
            };
            let best = items[1..]
                .iter()
                .fold(first, |b, v| if order(v, b) == beyond { v } else { b });
            fr[reg(dst)] = best.clone();
        }
        Instr::Sort { a } => {
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let n = ordered(x.items())?.len() as u64;
            let work = rpl_bytecode::work::sort_units(n);
            moved(&mut fr[reg(a)], meter, most, left, work as usize)?.sort_by(order);
        }
        Instr::SortBy { a, i } => {
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            // Every element a record with field i, the keys of one kind.
            fn key(v: &Value, i: usize) -> Option<&Value> {
                match v {
                    Value::Agg(r) => r.items().get(i),
                    _ => None,
                }
            }
            let f = i.0 as usize;
            let keys = x
                .items()
                .iter()
                .map(|v| key(v, f).cloned())
                .collect::<Option<Vec<Value>>>()
                .ok_or(FaultKind::TypeConfusion)?;
            let n = ordered(&keys)?.len() as u64;
            let work = rpl_bytecode::work::sort_units(n);
            let it = moved(&mut fr[reg(a)], meter, most, left, work as usize)?;
            // Stable: records with equal keys keep their order.
            it.sort_by(|p, q| match (key(p, f), key(q, f)) {
                (Some(p), Some(q)) => order(p, q),
                _ => core::cmp::Ordering::Equal,
            });
        }
        Instr::Slice { dst, a, i } => {
            let (from, to) = (int(&fr[reg(i)])?, int(&fr[reg(i) + 1])?);
            let Value::Agg(x) = &fr[reg(a)] else {
                return Err(FaultKind::TypeConfusion.into());
            };
            let len = x.items().len();
            let at = |k: i64| usize::try_from(k).ok().filter(|&k| k <= len);
            let (Some(f), Some(t)) = (at(from), at(to)) else {
                let index = if at(from).is_none() { from } else { to };
                return Err(FaultKind::IndexOutOfRange { index, len }.into());
            };
            if f > t {
                return Err(FaultKind::IndexOutOfRange {
                    index: from,
                    len: t,
                }
                .into());
            }
            spend(most, left, (t - f) as u64)?;
            let part = meter
                .make_agg(x.items()[f..t].to_vec(), x.cap())
                .ok_or(FaultKind::MemoryLimit)?;
            fr[reg(dst)] = Value::Agg(part);
        }
        _ => return Err(FaultKind::TypeConfusion.into()),
    }
    Ok(())
}

// The order of `Min`, `Max` and `Sort`: ints, strings bytewise, floats
// in IEEE total order (-0 before +0, NaN after +inf). Only ever given
// values of one kind (`ordered`).
pub(crate) fn order(a: &Value, b: &Value) -> core::cmp::Ordering {
    match (a, b) {
        (Value::Int(x), Value::Int(y)) => x.cmp(y),
        (Value::Float(x), Value::Float(y)) => x.total_cmp(y),
        (Value::Str(x), Value::Str(y)) => x.as_str().cmp(y.as_str()),
        _ => core::cmp::Ordering::Equal,
    }
}
// `items`, if they are all ints, all floats or all strings (a
// verified list of an ordered type always is).
fn ordered(items: &[Value]) -> Result<&[Value], Cold> {
    let same = |v: &Value| {
        matches!(
            (&items[0], v),
            (Value::Int(_), Value::Int(_))
                | (Value::Float(_), Value::Float(_))
                | (Value::Str(_), Value::Str(_))
        )
    };
    if items.is_empty() || items.iter().all(same) {
        Ok(items)
    } else {
        Err(Cold::Fault(FaultKind::TypeConfusion))
    }
}
// The items of the list in `v`, to write, after charging the copy (if
// shared) and the `shifted` elements a write moves, in one spend, so
// that a yield leaves nothing done.
pub(crate) fn moved<'v>(
    v: &'v mut Value,
    meter: &StrMeter,
    most: u64,
    left: &mut u64,
    shifted: usize,
) -> Result<&'v mut Vec<Value>, Cold> {
    match v {
        Value::Agg(a) => {
            spend(most, left, a.copy_cost() + shifted as u64)?;
            a.make_mut(meter).ok_or(Cold::Fault(FaultKind::MemoryLimit))
        }
        _ => Err(Cold::Fault(FaultKind::TypeConfusion)),
    }
}
