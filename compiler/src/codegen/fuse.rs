//! Fused compare-and-branch. As lowered, `if x == k` is `EqImm t, x, k`
//! then `JmpIfNot t, off`, and `if x < k` is `LoadI u, k`, `LtI t, x, u`,
//! `JmpIfNot t, off`; where the branch reaches its target with an 8-bit
//! offset, each becomes one jump on the test that takes the branch: for
//! `JmpIfNot` the negated test, `JmpNeImm x, k, off` (`x != k`:
//! `JmpEqImm`), `JmpGeImm x, k, off` (`x > k`: `JmpLeImm`; `x <= k` and
//! `x >= k` as `x < k + 1` and `x > k - 1`); for `JmpIf` (the leaves of
//! `||`, and of `&&` under `!`) the test itself. A forward jump's
//! distance is known only once the body is laid out, so this runs on the
//! finished code: it deletes what each fused jump replaces and moves every
//! jump and line entry over the gaps.
//!
//! Only jumps the lowering marked are fused (`FnGen::cond_jumps`), with
//! the first register of the condition's temporaries: the compare's
//! result and the loaded constant must be among them, so that nothing
//! else reads them.

use super::relayout::{relayout, Edit};
use rpl_bytecode::instr::{Imm8, Instr, Reg, ShortJump};
use rpl_bytecode::module::Local;
use std::collections::BTreeSet;

/// Fuses the marked jumps of `code` (`marked`: the pc of each
/// `JmpIfNot`, and the first of its condition's temporaries) and moves
/// `lines` to match.
pub(super) fn fuse_branches(
    code: &mut Vec<Instr>,
    lines: &mut Vec<(u32, u32)>,
    locals: &mut [Local],
    marked: &[(usize, usize)],
) {
    if marked.is_empty() {
        return;
    }
    let target =
        |pc: usize, i: &Instr| i.jump_offset().map(|o| (pc as i64 + 1 + o as i64) as usize);
    let targets: BTreeSet<usize> = code
        .iter()
        .enumerate()
        .filter_map(|(pc, i)| target(pc, i))
        .collect();
    // What each instruction becomes: a fused jump at each marked jump's
    // pc, in place of what it replaces. The old distance bounds the new
    // one (deleting only shortens), so a jump that fits now fits after.
    let mut edits: Vec<Edit> = code.iter().map(|_| Edit::Keep).collect();
    let mut any = false;
    for &(q, temps) in marked {
        let Some((first, make)) = fusion(code, q, temps) else {
            continue;
        };
        // Nothing may jump into the middle of what is replaced (a jump
        // to its first instruction lands on the fused jump).
        if (first + 1..=q).any(|pc| targets.contains(&pc)) {
            continue;
        }
        for e in &mut edits[first..q] {
            *e = Edit::Drop;
        }
        edits[q] = Edit::With(vec![(make, target(q, &code[q]))], first);
        any = true;
    }
    if any {
        let fitted = relayout(code, lines, locals, &edits);
        debug_assert!(fitted, "a shorter jump fits");
    }
}

/// The fused jump for the `JmpIfNot` at `q`, and the pc of the first
/// instruction it replaces; `temps` is the first register of the
/// condition's temporaries.
fn fusion(code: &[Instr], q: usize, temps: usize) -> Option<(usize, Instr)> {
    // `taken`: whether the jump is taken when the condition holds.
    let (cond, off, taken) = match *code.get(q)? {
        Instr::JmpIfNot { cond, off } => (cond, off, false),
        Instr::JmpIf { cond, off } => (cond, off, true),
        _ => return None,
    };
    let off = ShortJump(i8::try_from(off.0).ok()?);
    let temp = |r: Reg| r.0 as usize >= temps;
    if !temp(cond) {
        return None;
    }
    match *code.get(q.checked_sub(1)?)? {
        // The compare may not read its own result.
        Instr::EqImm { dst, a, imm } | Instr::NeImm { dst, a, imm } if dst == cond && a != cond => {
            // Jump when equal: `EqImm` taken, or `NeImm` not taken.
            let on_equal = matches!(code[q - 1], Instr::EqImm { .. }) == taken;
            Some((
                q - 1,
                if on_equal {
                    Instr::JmpEqImm { a, imm, off }
                } else {
                    Instr::JmpNeImm { a, imm, off }
                },
            ))
        }
        // Floats: `x < y` (and `y > x`) on two registers, NaN kept apart:
        // the jump when the test fails is "not less", not "greater or
        // equal".
        Instr::LtF { dst, a, b } if dst == cond && a != cond && b != cond => Some((
            q - 1,
            if taken {
                Instr::JmpLtF { a, b, off }
            } else {
                Instr::JmpNotLtF { a, b, off }
            },
        )),
        cmp @ (Instr::LtI { dst, a, b } | Instr::LeI { dst, a, b }) if dst == cond => {
            let Instr::LoadI { dst: u, imm } = *code.get(q.checked_sub(2)?)? else {
                return None;
            };
            // The constant is one operand, in a temporary of its own; the
            // other is the value tested.
            if !temp(u) || u == cond || (a == u) == (b == u) {
                return None;
            }
            let (x, on_right) = if b == u { (a, true) } else { (b, false) };
            if x == cond {
                return None;
            }
            let k = i64::from(imm.0);
            let le = matches!(cmp, Instr::LeI { .. });
            // The test as `x >= k'` or `x <= k'`: `x < k` is `x <= k - 1`,
            // `k < x` is `x >= k + 1`, `x <= k` and `k <= x` as written.
            let (ge, k) = match (on_right, le) {
                (true, false) => (false, k - 1),
                (false, false) => (true, k + 1),
                (true, true) => (false, k),
                (false, true) => (true, k),
            };
            // Jump when the test fails, for `JmpIfNot`: `x >= k'` fails as
            // `x <= k' - 1`, `x <= k'` as `x >= k' + 1`.
            let (ge, k) = match (taken, ge) {
                (true, _) => (ge, k),
                (false, true) => (false, k - 1),
                (false, false) => (true, k + 1),
            };
            let imm = Imm8(i8::try_from(k).ok()?);
            let a = x;
            Some((
                q - 2,
                if ge {
                    Instr::JmpGeImm { a, imm, off }
                } else {
                    Instr::JmpLeImm { a, imm, off }
                },
            ))
        }
        _ => None,
    }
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
        // `x` from the load to the end, `y` over the pair that fuses.
        let local = |name: &str, from, to| Local {
            name: name.into(),
            reg: 1,
            ty: rpl_bytecode::Type::Int,
            from,
            to,
        };
        let mut locals = [local("x", 2, 5), local("y", 0, 2)];
        fuse_branches(&mut code, &mut lines, &mut locals, &[(1, 2)]);
        assert_eq!(locals, [local("x", 1, 4), local("y", 0, 1)]);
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
        // `r2 := r0 != 0; if !r2 jump off`: a pair fusion would take.
        let pair = |off: i16| {
            [
                Instr::NeImm {
                    dst: Reg(2),
                    a: Reg(0),
                    imm: Imm8(0),
                },
                Instr::JmpIfNot {
                    cond: Reg(2),
                    off: Jump(off),
                },
            ]
        };
        let mut code = pair(300).to_vec();
        let before = code.clone();
        fuse_branches(&mut code, &mut vec![(0, 1)], &mut [], &[(1, 2)]);
        assert_eq!(code, before);
        let mut code = vec![Instr::Jmp { off: Jump(1) }];
        code.extend(pair(0));
        code.push(Instr::Jmp { off: Jump(-2) });
        let before = code.clone();
        fuse_branches(&mut code, &mut vec![(0, 1)], &mut [], &[(2, 2)]);
        assert_eq!(code, before);
    }

    fn triple(
        cmp: fn(Reg, Reg, Reg) -> Instr,
        k: i16,
        const_right: bool,
        temps: usize,
    ) -> Vec<Instr> {
        triple_on(cmp, k, const_right, temps, false)
    }

    /// `triple`, the jump taken when the test holds (`JmpIf`) if `taken`.
    fn triple_on(
        cmp: fn(Reg, Reg, Reg) -> Instr,
        k: i16,
        const_right: bool,
        temps: usize,
        taken: bool,
    ) -> Vec<Instr> {
        let mut code = vec![
            Instr::LoadI {
                dst: Reg(3),
                imm: rpl_bytecode::instr::Imm16(k),
            },
            if const_right {
                cmp(Reg(4), Reg(0), Reg(3))
            } else {
                cmp(Reg(4), Reg(3), Reg(0))
            },
            if taken {
                Instr::JmpIf {
                    cond: Reg(4),
                    off: Jump(1),
                }
            } else {
                Instr::JmpIfNot {
                    cond: Reg(4),
                    off: Jump(1),
                }
            },
            Instr::RetNone {},
            Instr::RetNone {},
        ];
        fuse_branches(&mut code, &mut vec![(0, 1)], &mut [], &[(2, temps)]);
        code
    }

    fn lt(dst: Reg, a: Reg, b: Reg) -> Instr {
        Instr::LtI { dst, a, b }
    }

    fn le(dst: Reg, a: Reg, b: Reg) -> Instr {
        Instr::LeI { dst, a, b }
    }

    #[test]
    fn an_ordering_with_a_small_constant_fuses_to_the_negated_test() {
        let off = ShortJump(1);
        let a = Reg(0);
        let fused = |imm: i8, ge: bool| {
            let imm = Imm8(imm);
            let j = if ge {
                Instr::JmpGeImm { a, imm, off }
            } else {
                Instr::JmpLeImm { a, imm, off }
            };
            vec![j, Instr::RetNone {}, Instr::RetNone {}]
        };
        // x < 5 fails as x >= 5; 5 < x as x <= 5; x <= 5 as x >= 6;
        // 5 <= x as x <= 4.
        assert_eq!(triple(lt, 5, true, 3), fused(5, true));
        assert_eq!(triple(lt, 5, false, 3), fused(5, false));
        assert_eq!(triple(le, 5, true, 3), fused(6, true));
        assert_eq!(triple(le, 5, false, 3), fused(4, false));
        assert_eq!(triple(lt, -128, true, 3), fused(-128, true));
        // Taken when the test holds (`||`): x < 5 as x <= 4; 5 < x as
        // x >= 6; x <= 5 and 5 <= x as written.
        assert_eq!(triple_on(lt, 5, true, 3, true), fused(4, false));
        assert_eq!(triple_on(lt, 5, false, 3, true), fused(6, true));
        assert_eq!(triple_on(le, 5, true, 3, true), fused(5, false));
        assert_eq!(triple_on(le, 5, false, 3, true), fused(5, true));
        // x < -128 would be x <= -129: it stays.
        assert_eq!(triple_on(lt, -128, true, 3, true).len(), 5);
    }

    #[test]
    fn an_equality_taken_when_it_holds_fuses_to_itself() {
        let run = |eq: bool| {
            let (dst, a, imm) = (Reg(4), Reg(0), Imm8(7));
            let mut code = vec![
                if eq {
                    Instr::EqImm { dst, a, imm }
                } else {
                    Instr::NeImm { dst, a, imm }
                },
                Instr::JmpIf {
                    cond: dst,
                    off: Jump(1),
                },
                Instr::RetNone {},
                Instr::RetNone {},
            ];
            fuse_branches(&mut code, &mut vec![(0, 1)], &mut [], &[(1, 4)]);
            code[0]
        };
        let off = ShortJump(1);
        assert_eq!(
            run(true),
            Instr::JmpEqImm {
                a: Reg(0),
                imm: Imm8(7),
                off
            }
        );
        assert_eq!(
            run(false),
            Instr::JmpNeImm {
                a: Reg(0),
                imm: Imm8(7),
                off
            }
        );
    }

    #[test]
    fn an_ordering_stays_when_its_constant_does_not_fit_or_is_no_temporary() {
        // k + 1 past 8 bits, k past 8 bits.
        assert_eq!(triple(le, 127, true, 3).len(), 5);
        assert_eq!(triple(le, -128, false, 3).len(), 5);
        assert_eq!(triple(lt, 200, true, 3).len(), 5);
        // The loaded register is below the temporaries (a local): its
        // load must stay.
        assert_eq!(triple(lt, 5, true, 4).len(), 5);
        assert_eq!(triple(lt, 5, true, 3).len(), 3);
    }
}
