//! Static instruction bounds of bounded functions, computed on the code.
//!
//! A bounded function (a detector, hook, handler, or a plain function they
//! call) has only forward jumps, never blocks, and calls only bounded
//! functions with no cycle. Its bound is then the longest path through its
//! code: one per instruction, plus the callee's bound at each `Call`. The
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
            bounds[f as usize] = longest_path(m, f, &bounds)?;
            state[f as usize] = 2;
            stack.pop();
        }
    }
    Ok(bounds)
}

/// The longest path through `f`, given the bounds of its callees.
fn longest_path(m: &Module, f: u32, bounds: &[u32]) -> Result<u32, BoundError> {
    let code = &m.funcs[f as usize].code;
    let len = code.len();
    let mut cost = vec![0u64; len + 1];
    for pc in (0..len).rev() {
        let ins = code[pc];
        if ins.may_block() {
            return Err(BoundError::Blocks {
                func: f,
                pc: pc as u32,
            });
        }
        let own = 1 + match ins {
            Instr::Call { f: callee, .. } => {
                bounds.get(callee.0 as usize).copied().unwrap_or(0) as u64
            }
            _ => 0,
        };
        let mut next = 0u64;
        if !ins.is_terminator() {
            if pc + 1 >= len {
                return Err(BoundError::BadControl {
                    func: f,
                    pc: pc as u32,
                });
            }
            next = cost[pc + 1];
        }
        if let Some(off) = ins.jump_offset() {
            if off < 0 {
                return Err(BoundError::BackwardJump {
                    func: f,
                    pc: pc as u32,
                });
            }
            let target = pc + 1 + off as usize;
            if target >= len {
                return Err(BoundError::BadControl {
                    func: f,
                    pc: pc as u32,
                });
            }
            next = next.max(cost[target]);
        }
        cost[pc] = own + next;
        if cost[pc] > u32::MAX as u64 {
            return Err(BoundError::Overflow { func: f });
        }
    }
    Ok(cost.first().copied().unwrap_or(0) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instr::*;
    use crate::module::*;
    #[allow(unused_imports)]
    use crate::prelude::*;
    use crate::Type;

    fn func(kind: FuncKind, code: Vec<Instr>) -> Func {
        Func {
            name: "f".into(),
            kind,
            params: vec![],
            ret: Type::Unit,
            regs: 4,
            bound: 0,
            code,
            lines: vec![],
        }
    }

    const B: FuncKind = FuncKind::Plain { bounded: true };

    #[test]
    fn an_if_costs_its_longer_arm() {
        // 0 JmpIfNot +2; 1 LoadI; 2 LoadI; 3 RetNone  => longest 0,1,2,3 = 4
        let m = Module {
            funcs: vec![func(
                B,
                vec![
                    Instr::JmpIfNot {
                        cond: Reg(0),
                        off: Jump(2),
                    },
                    Instr::LoadI {
                        dst: Reg(1),
                        imm: Imm16(1),
                    },
                    Instr::LoadI {
                        dst: Reg(1),
                        imm: Imm16(2),
                    },
                    Instr::RetNone {},
                ],
            )],
            ..Module::default()
        };
        assert_eq!(compute_all(&m), Ok(vec![4]));
    }

    #[test]
    fn calls_add_the_callee_bound() {
        let m = Module {
            funcs: vec![
                func(
                    B,
                    vec![
                        Instr::Call {
                            f: FuncIdx(1),
                            base: Reg(0),
                        },
                        Instr::RetNone {},
                    ],
                ),
                func(
                    B,
                    vec![
                        Instr::LoadI {
                            dst: Reg(0),
                            imm: Imm16(1),
                        },
                        Instr::Ret { src: Reg(0) },
                    ],
                ),
            ],
            ..Module::default()
        };
        assert_eq!(compute_all(&m), Ok(vec![4, 2]));
    }

    #[test]
    fn loops_blocking_and_recursion_have_no_bound() {
        let back = Module {
            funcs: vec![func(B, vec![Instr::Jmp { off: Jump(-1) }])],
            ..Module::default()
        };
        assert_eq!(
            compute_all(&back),
            Err(BoundError::BackwardJump { func: 0, pc: 0 })
        );
        let wait = Module {
            funcs: vec![func(B, vec![Instr::WaitTick {}, Instr::RetNone {}])],
            ..Module::default()
        };
        assert_eq!(
            compute_all(&wait),
            Err(BoundError::Blocks { func: 0, pc: 0 })
        );
        let rec = Module {
            funcs: vec![func(
                B,
                vec![
                    Instr::Call {
                        f: FuncIdx(0),
                        base: Reg(0),
                    },
                    Instr::RetNone {},
                ],
            )],
            ..Module::default()
        };
        assert_eq!(compute_all(&rec), Err(BoundError::Recursive { func: 0 }));
        let unb = Module {
            funcs: vec![
                func(
                    B,
                    vec![
                        Instr::Call {
                            f: FuncIdx(1),
                            base: Reg(0),
                        },
                        Instr::RetNone {},
                    ],
                ),
                func(FuncKind::Behaviour, vec![Instr::RetNone {}]),
            ],
            ..Module::default()
        };
        assert!(matches!(
            compute_all(&unb),
            Err(BoundError::CallsUnbounded { .. })
        ));
        let fall = Module {
            funcs: vec![func(
                B,
                vec![Instr::LoadI {
                    dst: Reg(0),
                    imm: Imm16(0),
                }],
            )],
            ..Module::default()
        };
        assert_eq!(
            compute_all(&fall),
            Err(BoundError::BadControl { func: 0, pc: 0 })
        );
    }
}
