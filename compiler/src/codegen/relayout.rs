//! Rewriting a laid-out body: each instruction stays, goes, or gives its
//! place to others; every jump is re-aimed at where its target went and
//! every instruction keeps a line. The one mechanism under the passes that
//! change a body once its offsets are known (`fuse.rs`, `step.rs`).

use rpl_bytecode::instr::Instr;
use rpl_bytecode::module::Local;

/// What becomes of one instruction.
pub(super) enum Edit {
    Keep,
    /// Gone; what jumped to it lands on what follows.
    Drop,
    /// These in its place, each with the old pc it jumps to (if it is a
    /// jump), all on the line old pc `line` was on.
    With(Vec<(Instr, Option<usize>)>, usize),
}

/// Applies `edits` (one per instruction) to `code`, `lines` and the
/// locals' scopes (each from where its first instruction went to where
/// the one after its last went). Returns `false`, changing nothing, when
/// a jump would not fit its offset.
pub(super) fn relayout(
    code: &mut Vec<Instr>,
    lines: &mut Vec<(u32, u32)>,
    locals: &mut [Local],
    edits: &[Edit],
) -> bool {
    let target = |pc: usize, off: i32| (pc as i64 + 1 + off as i64) as usize;
    // New pc of each old one, and one past the end.
    let mut new_pc = Vec::with_capacity(code.len() + 1);
    let mut n = 0usize;
    for e in edits {
        new_pc.push(n);
        n += match e {
            Edit::Keep => 1,
            Edit::Drop => 0,
            Edit::With(items, _) => items.len(),
        };
    }
    new_pc.push(n);
    let aim = |i: Instr, to: usize, at: usize| {
        let to = *new_pc.get(to)?;
        i.with_jump_offset(to as i32 - (at as i32 + 1))
    };
    let old_lines = per_pc(lines, code.len());
    let mut out = Vec::with_capacity(n);
    let mut line_of = Vec::with_capacity(n);
    for (pc, (&i, e)) in code.iter().zip(edits).enumerate() {
        match e {
            Edit::Drop => {}
            Edit::Keep => {
                let moved = match i.jump_offset() {
                    Some(off) => match aim(i, target(pc, off), out.len()) {
                        Some(m) => m,
                        None => return false,
                    },
                    None => i,
                };
                out.push(moved);
                line_of.push(old_lines[pc]);
            }
            Edit::With(items, line) => {
                for &(i, to) in items {
                    let moved = match to {
                        Some(to) => match aim(i, to, out.len()) {
                            Some(m) => m,
                            None => return false,
                        },
                        None => i,
                    };
                    out.push(moved);
                    line_of.push(old_lines[*line]);
                }
            }
        }
    }
    *code = out;
    for l in locals.iter_mut() {
        let at = |pc: u32| new_pc.get(pc as usize).map_or(n, |&p| p) as u32;
        (l.from, l.to) = (at(l.from), at(l.to));
    }
    let mut packed: Vec<(u32, u32)> = Vec::new();
    for (pc, &line) in line_of.iter().enumerate() {
        if packed.last().is_none_or(|&(_, l)| l != line) {
            packed.push((pc as u32, line));
        }
    }
    *lines = packed;
    true
}

/// The line of each of `len` instructions, from the table of runs.
fn per_pc(lines: &[(u32, u32)], len: usize) -> Vec<u32> {
    let mut out = vec![0; len];
    for (k, &(pc, line)) in lines.iter().enumerate() {
        let end = lines.get(k + 1).map_or(len, |&(next, _)| next as usize);
        for slot in out.iter_mut().take(end).skip(pc as usize) {
            *slot = line;
        }
    }
    out
}
