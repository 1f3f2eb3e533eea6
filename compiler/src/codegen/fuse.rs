//! Fused compare-and-branch: `if x == k` is `EqImm t, x, k` then
//! `JmpIfNot t, off` as lowered; where the branch reaches its target with
//! an 8-bit offset, the pair becomes one `JmpNeImm x, k, off` (and
//! `x != k` one `JmpEqImm`). A forward jump's distance is known only once
//! the body is laid out, so this runs on the finished code: it deletes
//! each pair's first instruction and moves every jump and line entry
//! over the gaps.
//!
//! Only pairs the lowering marked are fused (`FnGen::cond_jump_false`):
//! there the compare's result is a temporary that nothing else reads.

use rpl_bytecode::instr::{Instr, Reg, ShortJump};

/// Fuses the marked pairs of `code` (`pairs`: the pc of each pair's
/// `JmpIfNot`) and moves `lines` to match.
pub(super) fn fuse_branches(code: &mut Vec<Instr>, lines: &mut Vec<(u32, u32)>, pairs: &[usize]) {
    if pairs.is_empty() {
        return;
    }
    let target =
        |pc: usize, i: &Instr| i.jump_offset().map(|o| (pc as i64 + 1 + o as i64) as usize);
    let targets: std::collections::BTreeSet<usize> = code
        .iter()
        .enumerate()
        .filter_map(|(pc, i)| target(pc, i))
        .collect();
    // The pairs to fuse, by their `JmpIfNot`, with the fused jump. The
    // old distance bounds the new one (deleting only shortens), so a pair
    // that fits now fits after.
    let mut fused: std::collections::BTreeMap<usize, Instr> = Default::default();
    for &q in pairs {
        let (Some(first), Some(&Instr::JmpIfNot { cond, off })) =
            (q.checked_sub(1).and_then(|p| code.get(p)), code.get(q))
        else {
            continue;
        };
        let Ok(short) = i8::try_from(off.0) else {
            continue;
        };
        let make = match *first {
            Instr::EqImm { dst, a, imm } if dst == cond => Instr::JmpNeImm {
                a,
                imm,
                off: ShortJump(short),
            },
            Instr::NeImm { dst, a, imm } if dst == cond => Instr::JmpEqImm {
                a,
                imm,
                off: ShortJump(short),
            },
            _ => continue,
        };
        // Nothing may jump between the two, nor may the compare read
        // its own result.
        if targets.contains(&q) || reads(first, cond) {
            continue;
        }
        fused.insert(q, make);
    }
    if fused.is_empty() {
        return;
    }
    // New pc of each old one (a deleted compare maps to its fused jump).
    let mut new_pc = Vec::with_capacity(code.len() + 1);
    let mut n = 0usize;
    for pc in 0..code.len() {
        new_pc.push(n);
        if !fused.contains_key(&(pc + 1)) {
            n += 1;
        }
    }
    new_pc.push(n);
    let mut out = Vec::with_capacity(n);
    for (pc, i) in code.iter().enumerate() {
        if fused.contains_key(&(pc + 1)) {
            continue;
        }
        let i = fused.get(&pc).copied().unwrap_or(*i);
        let moved = match target(pc, code.get(pc).expect("pc")) {
            Some(t) => {
                let off = new_pc[t] as i64 - (new_pc[pc] as i64 + 1);
                i.with_jump_offset(off as i32).expect("a shorter jump fits")
            }
            None => i,
        };
        out.push(moved);
    }
    *code = out;
    let mut moved: Vec<(u32, u32)> = Vec::with_capacity(lines.len());
    for &(pc, line) in lines.iter() {
        let at = new_pc[pc as usize] as u32;
        match moved.last_mut() {
            Some(last) if last.0 == at => {}
            _ => moved.push((at, line)),
        }
    }
    moved.dedup_by(|b, a| a.1 == b.1);
    *lines = moved;
}

/// Whether the compare reads register `r` (then its result is not dead).
fn reads(i: &Instr, r: Reg) -> bool {
    matches!(*i, Instr::EqImm { a, .. } | Instr::NeImm { a, .. } if a == r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpl_bytecode::instr::{Imm8, Jump};

    #[test]
    fn a_marked_pair_fuses_and_jumps_move_over_the_gap() {
        let mut code = vec![
            Instr::EqImm {
                dst: Reg(2),
                a: Reg(0),
                imm: Imm8(3),
            },
            Instr::JmpIfNot {
                cond: Reg(2),
                off: Jump(2),
            },
            Instr::LoadI {
                dst: Reg(1),
                imm: rpl_bytecode::instr::Imm16(1),
            },
            Instr::Jmp { off: Jump(-4) },
            Instr::RetNone {},
        ];
        let mut lines = vec![(0, 1), (2, 2), (4, 3)];
        fuse_branches(&mut code, &mut lines, &[1]);
        assert_eq!(
            code,
            [
                Instr::JmpNeImm {
                    a: Reg(0),
                    imm: Imm8(3),
                    off: ShortJump(2)
                },
                Instr::LoadI {
                    dst: Reg(1),
                    imm: rpl_bytecode::instr::Imm16(1)
                },
                Instr::Jmp { off: Jump(-3) },
                Instr::RetNone {},
            ]
        );
        assert_eq!(lines, [(0, 1), (1, 2), (3, 3)]);
    }

    #[test]
    fn a_pair_that_is_a_jump_target_or_too_far_stays() {
        let mut code = vec![
            Instr::NeImm {
                dst: Reg(2),
                a: Reg(0),
                imm: Imm8(0),
            },
            Instr::JmpIfNot {
                cond: Reg(2),
                off: Jump(300),
            },
        ];
        let before = code.clone();
        fuse_branches(&mut code, &mut vec![(0, 1)], &[1]);
        assert_eq!(code, before);
        let mut code = vec![
            Instr::Jmp { off: Jump(1) },
            Instr::NeImm {
                dst: Reg(2),
                a: Reg(0),
                imm: Imm8(0),
            },
            Instr::JmpIfNot {
                cond: Reg(2),
                off: Jump(0),
            },
            Instr::Jmp { off: Jump(-2) },
        ];
        let before = code.clone();
        fuse_branches(&mut code, &mut vec![(0, 1)], &[2]);
        assert_eq!(code, before);
    }
}
