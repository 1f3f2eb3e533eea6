//! The bounded map's instructions (spec/semantics.md §1, "Maps"): a map
//! is a list of `{ key, value }` pair records kept in key order, so a
//! lookup is a binary search and a walk is in key order. Each charges
//! its work before it changes anything (`rpl_bytecode::work`): the
//! search's steps, a shared map's copy, and the pairs an insert or a
//! removal moves.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::fault::FaultKind;
use crate::interp::{spend, Cold};
use crate::lists::{moved, order};
use rpl_bytecode::instr::Instr;
use rpl_bytecode::value::{Agg, StrMeter};
use rpl_bytecode::work::search_units;
use rpl_bytecode::Value;

/// Runs map instruction `ins` on the frame `fr`, spending from `left` (its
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
    match ins {
        Instr::MapGet { dst, a, k }
        | Instr::MapGetOr { dst, a, k }
        | Instr::MapHas { dst, a, k } => {
            let x = map(&fr[reg(a)])?;
            spend(most, left, search_units(x.items().len() as u64))?;
            let found = match find(x.items(), &fr[reg(k)])? {
                Ok(i) => Some(value_of(&x.items()[i])?.clone()),
                Err(_) => None,
            };
            match (ins, found) {
                (Instr::MapHas { .. }, f) => fr[reg(dst)] = Value::Int(f.is_some() as i64),
                (_, Some(v)) => fr[reg(dst)] = v,
                (Instr::MapGet { .. }, None) => {
                    return Err(FaultKind::NoKey {
                        key: shown(&fr[reg(k)]),
                    }
                    .into())
                }
                // `get_or`: the default stays in `dst`.
                (_, None) => {}
            }
        }
        Instr::MapInsert { a, k, v } => {
            let x = map(&fr[reg(a)])?;
            let (len, cap) = (x.items().len(), x.cap());
            let search = search_units(len as u64) as usize;
            let at = find(x.items(), &fr[reg(k)])?;
            if at.is_err() && len >= cap as usize {
                return Err(FaultKind::MapFull { cap }.into());
            }
            // Charged before the pair is made, so that a yield makes
            // nothing.
            let shifted = at.err().map_or(0, |i| len - i);
            let pair = vec![fr[reg(k)].clone(), fr[reg(v)].clone()];
            let items = moved(&mut fr[reg(a)], meter, most, left, search + shifted)?;
            let pair = Value::Agg(meter.make_agg(pair, 2).ok_or(FaultKind::MemoryLimit)?);
            match at {
                Ok(i) => items[i] = pair,
                Err(i) => items.insert(i, pair),
            }
        }
        Instr::MapRemove { dst, a, k } => {
            let x = map(&fr[reg(a)])?;
            let len = x.items().len();
            let search = search_units(len as u64) as usize;
            match find(x.items(), &fr[reg(k)])? {
                Ok(i) => {
                    moved(&mut fr[reg(a)], meter, most, left, search + len - 1 - i)?.remove(i);
                    fr[reg(dst)] = Value::Int(1);
                }
                Err(_) => {
                    spend(most, left, search as u64)?;
                    fr[reg(dst)] = Value::Int(0);
                }
            }
        }
        _ => return Err(FaultKind::TypeConfusion.into()),
    }
    Ok(())
}

fn map(v: &Value) -> Result<&Agg, Cold> {
    match v {
        Value::Agg(x) => Ok(x),
        _ => Err(FaultKind::TypeConfusion.into()),
    }
}

/// The place of `key` among the pairs: `Ok` where it is, `Err` where it
/// would go.
fn find(pairs: &[Value], key: &Value) -> Result<Result<usize, usize>, Cold> {
    let mut bad = false;
    let at = pairs.binary_search_by(|p| match p {
        Value::Agg(p) if p.items().len() == 2 => order(&p.items()[0], key),
        _ => {
            bad = true;
            core::cmp::Ordering::Equal
        }
    });
    if bad || !matches!(key, Value::Int(_) | Value::Str(_)) {
        return Err(FaultKind::TypeConfusion.into());
    }
    Ok(at)
}

fn value_of(pair: &Value) -> Result<&Value, Cold> {
    match pair {
        Value::Agg(p) if p.items().len() == 2 => Ok(&p.items()[1]),
        _ => Err(FaultKind::TypeConfusion.into()),
    }
}

/// A key as a fault message shows it.
fn shown(key: &Value) -> String {
    match key {
        Value::Int(x) => format!("{x}"),
        Value::Str(s) => format!("{:?}", s.as_str()),
        _ => "?".to_owned(),
    }
}
