//! Static instruction bounds of bounded functions, computed on the code.
//!
//! A bounded function (a detector, hook, handler, or a plain function they
//! call) has only forward jumps, never blocks, and calls only bounded
//! functions with no cycle. Its bound is then the longest path through its
//! code: one per instruction, plus the most work an instruction on an
//! aggregate may charge (`work.rs`), plus the callee's bound at each `Call`. The
//! compiler writes the bound into the module and the verifier recomputes
//! it, so the bound a scheduler relies on is never taken on trust.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::Instr;
use crate::module::Module;

/// Instructions all bounded code may run in one tick unless the embedder
/// sets another budget (`Config::bounded_budget`). The compiler warns
/// (`W0422`) about a detector, handler or hook whose bound passes it.
pub const DEFAULT_BOUNDED_BUDGET: u64 = 1_000_000;

/// Why a function has no static bound. Each names the function (`func`)
/// and, where it is about one, the instruction (`pc`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BoundError {
    /// A jump at `pc` goes backward (or to itself).
    #[allow(missing_docs)]
    BackwardJump { func: u32, pc: u32 },
    /// The instruction at `pc` may block.
    #[allow(missing_docs)]
    Blocks { func: u32, pc: u32 },
    /// The call at `pc` goes to a function that is not bounded.
    #[allow(missing_docs)]
    CallsUnbounded { func: u32, pc: u32, callee: u32 },
    /// Bounded functions call each other in a cycle through `func`.
    #[allow(missing_docs)]
    Recursive { func: u32 },
    /// A jump leaves the code or the function falls off its end.
    #[allow(missing_docs)]
    BadControl { func: u32, pc: u32 },
    /// The bound does not fit in 32 bits.
    #[allow(missing_docs)]
    Overflow { func: u32 },
}

/// The bound of every bounded function (0 for the others).
///
/// # Errors
/// The first function that breaks a rule of bounded code.
pub fn compute_all(m: &Module) -> Result<Vec<u32>, BoundError> {
    let n = m.funcs.len();
    // 0 = not yet, 1 = in progress, 2 = done.
    let mut state = vec![0u8; n];
    let mut bounds = vec![0u32; n];
    let weights = crate::work::Weights::of(&m.types);
    for root in 0..n {
        if !m.funcs[root].kind.is_bounded() || state[root] == 2 {
            continue;
        }
        // Iterative depth-first post-order over calls.
        let mut stack: Vec<(u32, usize)> = vec![(root as u32, 0)];
        state[root] = 1;
        while let Some(&mut (f, ref mut next)) = stack.last_mut() {
            let code = &m.funcs[f as usize].code;
            let mut pushed = false;
            while *next < code.len() {
                let pc = *next;
                *next += 1;
                if let Instr::Call { f: callee, .. } = code[pc] {
                    let c = callee.0 as usize;
                    if c >= n || !m.funcs[c].kind.is_bounded() {
                        return Err(BoundError::CallsUnbounded {
                            func: f,
                            pc: pc as u32,
                            callee: callee.0 as u32,
                        });
                    }
                    match state[c] {
                        0 => {
                            state[c] = 1;
                            stack.push((c as u32, 0));
                            pushed = true;
                            break;
                        }
                        1 => return Err(BoundError::Recursive { func: c as u32 }),
                        _ => {}
                    }
                }
            }
            if pushed {
                continue;
            }
            bounds[f as usize] = longest_path(m, f, &bounds, &weights)?;
            state[f as usize] = 2;
            stack.pop();
        }
    }
    Ok(bounds)
}

/// A bounded loop being walked: its first and last (`LoopBack`) pc, and
/// the most that one of its exits costs after it.
struct Region {
    head: usize,
    back: usize,
    exit: u64,
}

/// The longest path through `f`, given the bounds of its callees.
///
/// The only backward jump allowed is a `LoopBack` at `b` to `h`, right
/// after a `LoopInit` at `h - 1` with the same counter register and a trip
/// count `k`: the loop `h..=b`. Loops nest properly; control enters one only
/// at `h` from `h - 1`, and leaves it only to the code around it (`break`
/// and the loop's end: never two levels at once). Then one pass costs at
/// most `iter`, the longest path from `h` to the back edge or an exit, the
/// loop at most `k × iter` plus its dearest exit. (The verifier's kind check
/// makes the counter a register only `LoopInit` writes.)
fn longest_path(
    m: &Module,
    f: u32,
    bounds: &[u32],
    weights: &crate::work::Weights,
) -> Result<u32, BoundError> {
    let code = &m.funcs[f as usize].code;
    let len = code.len();
    let bad = |pc: usize| BoundError::BadControl {
        func: f,
        pc: pc as u32,
    };
    // `cost[pc]`: the longest path from `pc` to leaving the innermost loop
    // around it (or the function). `depth[pc]`: how many loops are around it.
    let mut cost = vec![0u64; len + 1];
    let regs = crate::work::RegTypes::of(m, &m.funcs[f as usize]);
    let mut depth = vec![0u32; len + 1];
    let mut open: Vec<Region> = Vec::new();
    let mut succ: Vec<usize> = Vec::new();
    for pc in (0..len).rev() {
        let ins = code[pc];
        if ins.may_block() {
            return Err(BoundError::Blocks {
                func: f,
                pc: pc as u32,
            });
        }
        let own = match ins {
            Instr::Call { f: callee, .. } => {
                bounds.get(callee.0 as usize).copied().unwrap_or(0) as u64
            }
            _ => 0,
        }
        .saturating_add(1)
        .saturating_add(crate::work::extra(m, weights, &regs, ins));
        if let Instr::LoopBack { c, off } = ins {
            // A new innermost loop `head..=pc`.
            let head = pc as i64 + 1 + off.0 as i64;
            let inside = open.last().map_or(0, |r| r.head);
            if off.0 >= 0 || head < 1 || (head as usize) - 1 < inside {
                return Err(BoundError::BackwardJump {
                    func: f,
                    pc: pc as u32,
                });
            }
            let head = head as usize;
            match code[head - 1] {
                Instr::LoopInit { c: c0, k } if c0 == c && k.0 >= 1 => {}
                _ => {
                    return Err(BoundError::BackwardJump {
                        func: f,
                        pc: pc as u32,
                    })
                }
            }
            if pc + 1 >= len {
                return Err(bad(pc));
            }
            let level = open.len() as u32;
            open.push(Region {
                head,
                back: pc,
                exit: cost[pc + 1],
            });
            depth[pc] = level + 1;
            cost[pc] = own;
            continue;
        }
        let level = open.len() as u32;
        depth[pc] = level;
        // Where control goes: the next instruction, and where it jumps
        // (`flow.rs`: a `Switch` to each entry's target).
        succ.clear();
        if !ins.is_terminator() {
            if pc + 1 >= len {
                return Err(bad(pc));
            }
            succ.push(pc + 1);
        }
        if matches!(crate::flow::table(code, pc), Some(Err(_))) {
            return Err(bad(pc));
        }
        for target in crate::flow::jump_targets(code, pc) {
            if target <= pc as i64 {
                return Err(BoundError::BackwardJump {
                    func: f,
                    pc: pc as u32,
                });
            }
            if target >= len as i64 {
                return Err(bad(pc));
            }
            succ.push(target as usize);
        }
        let mut next = 0u64;
        for &t in &succ {
            if depth[t] == level && open.last().is_none_or(|r| t <= r.back) {
                // Within the same loop (or both outside every loop).
                next = next.max(cost[t]);
            } else if level > 0 && depth[t] == level - 1 && open.last().is_some_and(|r| t > r.back)
            {
                // An exit to the code around the loop.
                if let Some(r) = open.last_mut() {
                    r.exit = r.exit.max(cost[t]);
                }
            } else {
                // Into a loop other than at its head, or out of two.
                return Err(bad(pc));
            }
        }
        cost[pc] = own + next;
        // The head of the innermost loop: the loop becomes one step of the
        // code around it.
        while let Some(r) = open.last() {
            if r.head != pc {
                break;
            }
            let Instr::LoopInit { k, .. } = code[pc - 1] else {
                return Err(bad(pc));
            };
            let total = u64::from(k.0)
                .checked_mul(cost[pc])
                .and_then(|x| x.checked_add(r.exit))
                .ok_or(BoundError::Overflow { func: f })?;
            open.pop();
            cost[pc] = total;
            depth[pc] = open.len() as u32;
        }
        if cost[pc] > u32::MAX as u64 {
            return Err(BoundError::Overflow { func: f });
        }
    }
    if !open.is_empty() {
        return Err(bad(0));
    }
    Ok(cost.first().copied().unwrap_or(0) as u32)
}

#[cfg(test)]
mod tests {
    //! The cases as listings (`crate::asm`): a bounded function `fN` of
    //! four registers per listing line group.
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    /// The bounds of the functions of `listing`.
    fn bounds(listing: &str) -> Result<Vec<u32>, BoundError> {
        compute_all(&crate::asm::assemble(listing).expect("the listing assembles"))
    }

    /// `code` as function 0, bounded, of four registers.
    fn one(code: &str) -> Result<Vec<u32>, BoundError> {
        bounds(&format!(
            "fn0 `f` (Plain {{ bounded: true }}) () -> (), 4 registers\n{code}"
        ))
    }

    #[test]
    fn an_if_costs_its_longer_arm() {
        // The longest path is 0, 1, 2, 3.
        let b = one("
            0000 JmpIfNot r0, +2
            0001 LoadI r1, 1
            0002 LoadI r1, 2
            0003 RetNone");
        assert_eq!(b, Ok(vec![4]));
    }

    #[test]
    fn calls_add_the_callee_bound() {
        let b = bounds(
            "
            fn0 `f` (Plain { bounded: true }) () -> (), 4 registers
              0000 Call fn1, r0
              0001 RetNone
            fn1 `g` (Plain { bounded: true }) () -> int, 4 registers
              0000 LoadI r0, 1
              0001 Ret r0",
        );
        assert_eq!(b, Ok(vec![4, 2]));
    }

    #[test]
    fn loops_blocking_and_recursion_have_no_bound() {
        assert_eq!(
            one("0000 Jmp -1"),
            Err(BoundError::BackwardJump { func: 0, pc: 0 })
        );
        assert_eq!(
            one("0000 WaitTick\n0001 RetNone"),
            Err(BoundError::Blocks { func: 0, pc: 0 })
        );
        assert_eq!(
            one("0000 Call fn0, r0\n0001 RetNone"),
            Err(BoundError::Recursive { func: 0 })
        );
        let unbounded = bounds(
            "
            fn0 `f` (Plain { bounded: true }) () -> (), 4 registers
              0000 Call fn1, r0
              0001 RetNone
            fn1 `$B` (Behaviour) () -> (), 4 registers
              0000 RetNone",
        );
        assert!(matches!(unbounded, Err(BoundError::CallsUnbounded { .. })));
        assert_eq!(
            one("0000 LoadI r0, 0"),
            Err(BoundError::BadControl { func: 0, pc: 0 })
        );
    }

    #[test]
    fn a_bounded_loop_costs_its_trips_times_a_pass_plus_its_exit() {
        // A pass is 1..=3 (3), the exit 4..=5 (2): 1 + 3 × 3 + 2.
        let b = one("
            0000 LoopInit r1, 3
            0001 JmpIf r0, +2
            0002 LoadI r2, 1
            0003 LoopBack r1, -3
            0004 LoadI r2, 2
            0005 RetNone");
        assert_eq!(b, Ok(vec![12]));
        // Nested: the inner loop (2 trips of LoadI + LoopBack = 4) in an
        // outer of 4 trips, whose pass is LoopInit 1 + 4 + LoopBack 1.
        let b = one("
            0000 LoopInit r1, 4
            0001 LoopInit r2, 2
            0002 LoadI r3, 1
            0003 LoopBack r2, -2
            0004 LoopBack r1, -4
            0005 RetNone");
        assert_eq!(b, Ok(vec![1 + 4 * 6 + 1]));
    }

    #[test]
    fn a_loop_without_its_init_or_entered_in_the_middle_has_no_bound() {
        assert_eq!(
            one("0000 LoadI r1, 3\n0001 LoopBack r1, -2\n0002 RetNone"),
            Err(BoundError::BackwardJump { func: 0, pc: 1 })
        );
        assert!(one("0000 LoopInit r2, 3\n0001 LoopBack r1, -1\n0002 RetNone").is_err());
        let jump_in = one("
            0000 JmpIf r0, +2
            0001 LoopInit r1, 3
            0002 LoadI r2, 1
            0003 LoopBack r1, -2
            0004 RetNone");
        assert_eq!(jump_in, Err(BoundError::BadControl { func: 0, pc: 0 }));
    }
}
