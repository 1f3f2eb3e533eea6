//! A jump to a `for` loop's step runs the step in its place. The arms of
//! an `if` at the end of a loop body end in `Jmp X`, where X is the
//! loop's `ForLoop i, n, off`: each such jump becomes a copy of the step
//! (the same registers, the same loop top) and, after it, `Jmp X + 1`,
//! taken only when the copy falls through because the loop is done. A
//! pass then costs one instruction fewer on those arms: the copy counts
//! as the one step the pass would have run, so fuel per pass falls by the
//! jump. A jump, conditional or not, to the next instruction (what
//! shortening a chain of jumps can leave) goes. Runs on the finished
//! code, after `fuse.rs`; a body where any jump would no longer fit its
//! offset is left as it was (`relayout.rs`).

use super::relayout::{relayout, Edit};
use rpl_bytecode::flow;
use rpl_bytecode::instr::{Instr, Jump};
use rpl_bytecode::module::Local;

/// Sends each jump to a `Jmp` where that one goes (as far as its offset
/// reaches), then puts a copy of the step in place of each jump to a
/// `ForLoop` in `code`, and moves every jump and line entry to match.
pub(super) fn thread_steps(
    code: &mut Vec<Instr>,
    lines: &mut Vec<(u32, u32)>,
    locals: &mut [Local],
) {
    let target = |pc: usize, off: i32| (pc as i64 + 1 + off as i64) as usize;
    shorten_chains(code);
    // What becomes of each instruction; from the end, so that a jump over
    // jumps that go is known to reach its target next.
    let mut plan = vec![Plan::Keep; code.len()];
    let entries = flow::table_entries(code);
    for pc in (0..code.len()).rev() {
        // A loop's step and back edge count and change their counter; a
        // `Switch`'s entries are its table, one `Jmp` each in place.
        if entries[pc] || matches!(code[pc], Instr::ForLoop { .. } | Instr::LoopBack { .. }) {
            continue;
        }
        let Some(off) = code[pc].jump_offset() else {
            continue;
        };
        let x = target(pc, off);
        plan[pc] =
            if x > pc && x <= plan.len() && plan[pc + 1..x].iter().all(|p| matches!(p, Plan::Drop))
            {
                // A jump, taken or not, to the next instruction that stays
                // does nothing (its test has no effect).
                Plan::Drop
            } else if let (Instr::Jmp { .. }, Some(&Instr::ForLoop { off, .. })) =
                (code[pc], code.get(x))
            {
                Plan::Step(x, target(x, off.0.into()))
            } else {
                Plan::Keep
            };
    }
    if plan.iter().all(|p| matches!(p, Plan::Keep)) {
        return;
    }
    let edits: Vec<Edit> = plan
        .iter()
        .map(|p| match *p {
            Plan::Keep => Edit::Keep,
            Plan::Drop => Edit::Drop,
            // The copy and its exit are the loop's step: its line, as a
            // fault in it would be reported.
            Plan::Step(x, top) => Edit::With(
                vec![
                    (code[x], Some(top)),
                    (Instr::Jmp { off: Jump(0) }, Some(x + 1)),
                ],
                x,
            ),
        })
        .collect();
    // A body where a jump would no longer fit stays as it was.
    relayout(code, lines, locals, &edits);
}

/// A jump whose target is `Jmp` goes straight to where the chain ends
/// (the jumps in between run for nothing: an `if` nested at the end of an
/// `if` arm jumps to its end, which jumps to the outer end). Nothing
/// moves; a jump whose new offset would not fit keeps its target.
fn shorten_chains(code: &mut [Instr]) {
    let target = |pc: usize, off: i32| pc as i64 + 1 + off as i64;
    for pc in 0..code.len() {
        // A loop's own back edge keeps its loop top (bounded loops'
        // `Bound` rule reads it).
        if matches!(code[pc], Instr::ForLoop { .. } | Instr::LoopBack { .. }) {
            continue;
        }
        let Some(off) = code[pc].jump_offset() else {
            continue;
        };
        let mut to = target(pc, off);
        // At most as many hops as instructions: a cycle of jumps ends.
        for _ in 0..code.len() {
            match usize::try_from(to).ok().and_then(|t| code.get(t)) {
                Some(&Instr::Jmp { off }) if target(to as usize, off.0.into()) != to => {
                    to = target(to as usize, off.0.into());
                }
                _ => break,
            }
        }
        if to != target(pc, off) {
            if let Some(moved) = code[pc].with_jump_offset((to - (pc as i64 + 1)) as i32) {
                code[pc] = moved;
            }
        }
    }
}

/// What [`thread_steps`] does with an instruction.
#[derive(Clone, Copy)]
enum Plan {
    Keep,
    /// A jump to the step at this pc, whose loop starts at the second:
    /// the step's copy and a jump out.
    Step(usize, usize),
    /// A jump to the next instruction.
    Drop,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpl_bytecode::instr::{Imm16, Reg, ShortJump};

    fn step(off: i8) -> Instr {
        Instr::ForLoop {
            i: Reg(1),
            n: Reg(2),
            off: ShortJump(off),
        }
    }

    #[test]
    fn a_jump_to_the_step_becomes_the_step_and_a_jump_out() {
        // 0: LoadI; 1: Jmp -> 3 (the step); 2: LoadI; 3: ForLoop -> 0;
        // 4: RetNone.
        let load = Instr::LoadI {
            dst: Reg(0),
            imm: Imm16(1),
        };
        let mut code = vec![
            load,
            Instr::Jmp { off: Jump(1) },
            load,
            step(-4),
            Instr::RetNone {},
        ];
        let mut lines = vec![(0, 10), (3, 11), (4, 12)];
        thread_steps(&mut code, &mut lines, &mut []);
        assert_eq!(
            code,
            [
                load,
                step(-2),
                Instr::Jmp { off: Jump(2) },
                load,
                step(-5),
                Instr::RetNone {},
            ]
        );
        // The copy and its exit carry the step's line.
        assert_eq!(lines, [(0, 10), (1, 11), (3, 10), (4, 11), (5, 12)]);
    }

    #[test]
    fn a_body_whose_jumps_would_not_fit_is_left_alone() {
        // 0..=124: LoadI; 125: Jmp -> 127; 126: LoadI; 127: ForLoop -> 0
        // (-128, the farthest a step reaches); 128: RetNone. The copy
        // would push the step one further from its top than 8 bits hold.
        let load = Instr::LoadI {
            dst: Reg(0),
            imm: Imm16(1),
        };
        let mut code = vec![load; 125];
        code.push(Instr::Jmp { off: Jump(1) });
        code.push(load);
        code.push(step(-128));
        code.push(Instr::RetNone {});
        let before = code.clone();
        let mut lines = vec![(0, 1)];
        thread_steps(&mut code, &mut lines, &mut []);
        assert_eq!(code, before);
        assert_eq!(lines, [(0, 1)]);
        // One instruction less and it fits.
        code.remove(0);
        code[126] = step(-127);
        thread_steps(&mut code, &mut lines, &mut []);
        assert_eq!(code.len(), 129);
        assert_eq!(code[124], step(-125));
    }

    #[test]
    fn a_jump_to_a_jump_goes_where_the_chain_ends() {
        // 0: JmpIfNot -> 2; 1: Jmp -> 3; 2: Jmp -> 4; 3: Jmp -> 3 (a
        // cycle of one); 4: RetNone.
        let mut code = vec![
            Instr::JmpIfNot {
                cond: Reg(0),
                off: Jump(1),
            },
            Instr::Jmp { off: Jump(1) },
            Instr::Jmp { off: Jump(1) },
            Instr::Jmp { off: Jump(-1) },
            Instr::RetNone {},
        ];
        shorten_chains(&mut code);
        assert_eq!(
            code[0],
            Instr::JmpIfNot {
                cond: Reg(0),
                off: Jump(3)
            }
        );
        assert_eq!(code[1], Instr::Jmp { off: Jump(1) });
        assert_eq!(code[3], Instr::Jmp { off: Jump(-1) });
    }

    #[test]
    fn a_jump_to_the_next_instruction_goes() {
        let load = Instr::LoadI {
            dst: Reg(0),
            imm: Imm16(1),
        };
        let mut code = vec![
            load,
            Instr::Jmp { off: Jump(0) },
            Instr::JmpIfNot {
                cond: Reg(0),
                off: Jump(-3),
            },
            Instr::RetNone {},
        ];
        let mut lines = vec![(0, 1), (1, 2), (2, 3)];
        thread_steps(&mut code, &mut lines, &mut []);
        assert_eq!(
            code,
            [
                load,
                Instr::JmpIfNot {
                    cond: Reg(0),
                    off: Jump(-2)
                },
                Instr::RetNone {}
            ]
        );
        assert_eq!(lines, [(0, 1), (1, 3)]);
    }
}
