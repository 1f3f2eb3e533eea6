//! Positions in a run and the line stops among them.

use rpl_vm::probe::Runner;

/// A position in a run: tick `tick`, before its inputs are latched
/// (`step: None`) or before the instruction that is the `step`-th (from 0)
/// the tick runs. Positions order as the run passes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Pos {
    /// The tick.
    pub tick: u64,
    /// The instructions the tick ran before it; `None` at the tick's start.
    pub step: Option<u64>,
}

impl Pos {
    /// The start of tick `tick`.
    pub fn start(tick: u64) -> Pos {
        Pos { tick, step: None }
    }
}

/// A line stop: an instruction that starts a source line in its frame (or
/// starts a run). Stepping moves between these.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stop {
    /// Where it is.
    pub pos: Pos,
    /// Whose code runs.
    pub who: Runner,
    /// Which run of the tick it is in (runs count from 0 in each tick).
    pub run: u32,
    /// Its function.
    pub func: u32,
    /// Its instruction.
    pub pc: u32,
    /// The frames of its thread, 1 for the outermost.
    pub depth: usize,
    /// Its line in the program's joined source.
    pub line: u32,
    /// Whether it is the first stop of its run.
    pub first: bool,
}
