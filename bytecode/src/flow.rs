//! Where control goes from an instruction, stated once for the verifier,
//! the bound (`bound.rs`) and the code generator's passes: the next
//! instruction unless it is a terminator, a jump's target, and each entry's
//! target for a `Switch`, whose table is the `Jmp`s right after it.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::Instr;
use core::ops::Range;

/// `pc + 1 + off`, the target of a jump at `pc`; may be out of the code.
#[inline]
pub fn target(pc: usize, off: i32) -> i64 {
    pc as i64 + 1 + i64::from(off)
}

/// The table of the `Switch` at `pc`, as the range of its entries' pcs;
/// `None` when `code[pc]` is not a `Switch`, `Some(Err(e))` when entry pc
/// `e` is past the end of the code or not a `Jmp`.
pub fn table(code: &[Instr], pc: usize) -> Option<Result<Range<usize>, usize>> {
    let Some(Instr::Switch { n, .. }) = code.get(pc) else {
        return None;
    };
    let entries = pc + 1..pc + 2 + n.0 as usize;
    Some(
        match entries
            .clone()
            .find(|&e| !matches!(code.get(e), Some(Instr::Jmp { .. })))
        {
            Some(bad) => Err(bad),
            None => Ok(entries),
        },
    )
}

/// Where control goes when `code[pc]` jumps, as pcs that may be out of
/// the code (the verifier checks them): a jump's target; for a `Switch`,
/// each entry's target in table order (nothing for a table that is not
/// well formed, which the verifier rejects). The next instruction, where a
/// non-terminator falls, is not among them.
pub fn jump_targets(code: &[Instr], pc: usize) -> impl Iterator<Item = i64> + '_ {
    let one = code
        .get(pc)
        .and_then(|i| i.jump_offset())
        .map(|off| target(pc, off));
    let entries = match table(code, pc) {
        Some(Ok(r)) => r,
        _ => 0..0,
    };
    one.into_iter()
        .chain(entries.filter_map(move |e| code[e].jump_offset().map(|off| target(e, off))))
}

/// Whether `code[pc]` may go anywhere but the next instruction: a jump,
/// a `Switch` or another terminator. A basic block ends after it.
pub fn ends_block(ins: &Instr) -> bool {
    ins.jump_offset().is_some() || ins.is_terminator()
}

/// For each pc, whether it is an entry of a `Switch`'s table: passes that
/// drop or replace jumps leave those alone (an entry is data at a fixed
/// place), though they may re-aim them.
pub fn table_entries(code: &[Instr]) -> Vec<bool> {
    let mut out = vec![false; code.len()];
    for pc in 0..code.len() {
        if let Some(Ok(r)) = table(code, pc) {
            for e in r {
                out[e] = true;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instr::{Count, Imm8, Jump, Reg};

    fn switch(n: u8) -> Instr {
        Instr::Switch {
            a: Reg(0),
            lo: Imm8(0),
            n: Count(n),
        }
    }

    #[test]
    fn a_switch_goes_where_its_entries_go_in_table_order() {
        let j = |off| Instr::Jmp { off: Jump(off) };
        // 0: Switch n=2; 1..=3: entries; 4, 5, 6: arms.
        let code = [
            switch(2),
            j(3),
            j(1),
            j(1),
            Instr::RetNone {},
            Instr::RetNone {},
            Instr::RetNone {},
        ];
        assert_eq!(table(&code, 0), Some(Ok(1..4)));
        assert_eq!(jump_targets(&code, 0).collect::<Vec<_>>(), [5, 4, 5]);
        assert_eq!(
            table_entries(&code),
            [false, true, true, true, false, false, false]
        );
        assert_eq!(jump_targets(&code, 1).collect::<Vec<_>>(), [5]);
        assert!(
            ends_block(&code[0])
                && !ends_block(&Instr::LoadI {
                    dst: Reg(0),
                    imm: crate::instr::Imm16(0)
                })
        );
    }

    #[test]
    fn a_table_short_of_entries_or_with_another_instruction_is_not_one() {
        let code = [switch(1), Instr::Jmp { off: Jump(0) }];
        assert_eq!(table(&code, 0), Some(Err(2)));
        let code = [switch(0), Instr::RetNone {}];
        assert_eq!(table(&code, 0), Some(Err(1)));
        assert_eq!(jump_targets(&code, 0).count(), 0);
        assert_eq!(table(&code, 1), None);
    }
}
