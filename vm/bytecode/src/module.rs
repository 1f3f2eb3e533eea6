//! A compiled module: code, constants and the tables that describe the
//! agent (sensors, externs, events, behaviours, rules).
//!
//! Indices between tables are plain integers; the verifier
//! (`rpl_vm::verify`) checks every one of them before the module runs.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::instr::Instr;
use crate::Type;

/// A constant-pool entry.
#[derive(Clone, Debug, PartialEq)]
pub enum Const {
    Int(i64),
    Float(f64),
    Str(String),
}

/// What a function is for. Bounded kinds must be loop-free, must not block
/// and may call only bounded functions; the verifier checks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FuncKind {
    /// A script `fn`; bounded if every detector, hook or rule that calls it
    /// needs it to be (the compiler marks it).
    Plain { bounded: bool },
    /// A behaviour's main body.
    Behaviour,
    /// A behaviour's `on suspend/resume/quit` hook.
    Hook,
    /// A SensorEvent detector.
    Detector,
    /// A rule handler: returns 1 if its guard passed (and its body ran).
    Handler,
}

impl FuncKind {
    pub fn is_bounded(self) -> bool {
        match self {
            FuncKind::Plain { bounded } => bounded,
            FuncKind::Behaviour => false,
            FuncKind::Hook | FuncKind::Detector | FuncKind::Handler => true,
        }
    }
}

/// A code object: a function, a behaviour body, a hook, a detector or a
/// handler.
#[derive(Clone, Debug, PartialEq)]
pub struct Func {
    /// For the disassembler and fault messages: `fib`, `$CheckTrash`,
    /// `$CheckTrash.on_suspend`, `@BatteryLow.detector`, `rule 2 @E`.
    pub name: String,
    pub kind: FuncKind,
    /// The parameter types; parameters are registers `0..params.len()`.
    pub params: Vec<Type>,
    pub ret: Type,
    /// Registers the frame needs, parameters included.
    pub regs: u16,
    /// For bounded functions: the most instructions one call can execute,
    /// calls included. Zero for others.
    pub bound: u32,
    pub code: Vec<Instr>,
    /// `(first pc, source line)` pairs in pc order: the line of every
    /// instruction, for faults and the disassembler.
    pub lines: Vec<(u32, u32)>,
}

impl Func {
    /// The source line of the instruction at `pc`, if known.
    pub fn line_at(&self, pc: usize) -> Option<u32> {
        let i = self
            .lines
            .partition_point(|&(start, _)| start as usize <= pc);
        i.checked_sub(1).map(|i| self.lines[i].1)
    }
}

/// A sensor channel the host latches each tick.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorDef {
    pub name: String,
    pub ty: Type,
}

/// A host function the module imports.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternDef {
    pub name: String,
    pub params: Vec<Type>,
    pub ret: Type,
    pub is_async: bool,
}

/// A stdlib native the module imports, by name and signature, so that a
/// module built against another stdlib fails to load instead of calling
/// the wrong thing.
#[derive(Clone, Debug, PartialEq)]
pub struct NativeImport {
    pub name: String,
    pub params: Vec<Type>,
    pub ret: Type,
    /// For `log`, the only variadic native: unused (the `Log` instruction
    /// carries its count); otherwise the fixed parameter types above.
    pub variadic: bool,
}

/// A global variable and its initial value.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalDef {
    pub name: String,
    pub ty: Type,
    pub init: Const,
}

/// What makes an event occur, besides `emit` and the host.
#[derive(Clone, Debug, PartialEq)]
pub enum EventSource {
    /// A detector function, run when one of `inputs` (sensor indices)
    /// changed, and on the first tick.
    Detector { func: u32, inputs: Vec<u32> },
    /// Every `period` microseconds of virtual time, first at `t = period`.
    Every { period_us: i64 },
    /// Every `period` microseconds, aligned to the clock: at the times of
    /// day `from + k × period` (`every 15min from 00:00`), the first at or
    /// after the run's start.
    EveryFrom { period_us: i64, from_us: i64 },
    /// Once a day at this time of day (microseconds since midnight).
    At { time_us: i64 },
    /// Only `emit`, the host, or (for `@Fault`) the runtime.
    None,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EventDef {
    pub name: String,
    /// The values it carries, with their names.
    pub outputs: Vec<(String, Type)>,
    pub source: EventSource,
}

/// The hooks of a behaviour, by function index.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Hooks {
    pub on_suspend: Option<u32>,
    pub on_resume: Option<u32>,
    pub on_quit: Option<u32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct BehaviourDef {
    pub name: String,
    pub params: Vec<(String, Type)>,
    /// Resources it needs to run, by index.
    pub uses: Vec<u32>,
    /// Its main body.
    pub body: u32,
    pub hooks: Hooks,
}

/// One handler of a rule: index 0 is the top handler, the others are
/// nested, in preorder, each after its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct HandlerDef {
    pub event: u32,
    pub parent: Option<u32>,
    /// The handler's function: parameters are the bindings (the event's
    /// first values); it returns 1 if its guard passed.
    pub func: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RuleDef {
    /// Priority level: higher dispatches and runs first.
    pub level: u32,
    /// Rules this one preempts while live (`>>`), by index.
    pub preempts: Vec<u32>,
    pub handlers: Vec<HandlerDef>,
}

/// A whole compiled program.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Module {
    /// The source file name, for messages.
    pub source_name: String,
    pub consts: Vec<Const>,
    pub funcs: Vec<Func>,
    pub natives: Vec<NativeImport>,
    pub externs: Vec<ExternDef>,
    pub sensors: Vec<SensorDef>,
    pub resources: Vec<String>,
    pub globals: Vec<GlobalDef>,
    /// Event 0 is always the built-in `@Fault(behaviour, message)`.
    pub events: Vec<EventDef>,
    pub behaviours: Vec<BehaviourDef>,
    pub rules: Vec<RuleDef>,
    /// Slots of `when` edge state.
    pub sites: u32,
}

impl Module {
    /// The index of the event named `name`.
    pub fn event(&self, name: &str) -> Option<u32> {
        self.events
            .iter()
            .position(|e| e.name == name)
            .map(|i| i as u32)
    }

    /// The index of the behaviour named `name`.
    pub fn behaviour(&self, name: &str) -> Option<u32> {
        self.behaviours
            .iter()
            .position(|b| b.name == name)
            .map(|i| i as u32)
    }

    /// The index of the function named `name`.
    pub fn func(&self, name: &str) -> Option<u32> {
        self.funcs
            .iter()
            .position(|f| f.name == name)
            .map(|i| i as u32)
    }
}
