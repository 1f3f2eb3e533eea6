//! A compiled module: code, constants and the tables that describe the
//! agent (sensors, externs, events, behaviours, rules).
//!
//! Indices between tables are plain integers; the verifier
//! (`rpl_vm::verify`) checks every one of them before the module runs.
#[allow(unused_imports)]
use crate::prelude::*;

use crate::ids::{BehId, EventId, ExternId, FuncId, GlobalId, SensorId};
use crate::instr::Instr;
use crate::Type;

/// A constant-pool entry.
#[derive(Clone, Debug, PartialEq)]
pub enum Const {
    /// An int (bools and durations too).
    Int(i64),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// A record or a list of the type-table entry `.0`, with its fields or
    /// elements.
    Agg(u16, Vec<Const>),
}

impl Const {
    /// The constant as a value; a list's capacity comes from `types`.
    pub fn value(&self, types: &[crate::TypeDef]) -> crate::Value {
        use crate::{Agg, Str, TypeDef, Value};
        match self {
            Const::Int(i) => Value::Int(*i),
            Const::Float(x) => Value::Float(*x),
            Const::Str(s) => Value::Str(Str::unmetered(s.as_str())),
            Const::Agg(t, items) => {
                let cap = match types.get(*t as usize).and_then(TypeDef::items) {
                    Some((_, cap)) => cap,
                    _ => items.len() as u16,
                };
                Value::Agg(Agg::unmetered(
                    items.iter().map(|c| c.value(types)).collect(),
                    cap,
                ))
            }
        }
    }
}

/// What a function is for. Bounded kinds must be loop-free, must not block
/// and may call only bounded functions; the verifier checks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FuncKind {
    /// A script `fn`; bounded if every detector, hook or rule that calls it
    /// needs it to be (the compiler marks it).
    Plain {
        /// Whether bounded code calls it.
        bounded: bool,
    },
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
    /// Whether its code must have a static bound.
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
    /// What it is for.
    pub kind: FuncKind,
    /// The parameter types; parameters are registers `0..params.len()`.
    pub params: Vec<Type>,
    /// The return type (`unit` for none).
    pub ret: Type,
    /// Registers the frame needs, parameters included.
    pub regs: u16,
    /// For bounded functions: the most instructions one call can execute,
    /// calls included. Zero for others.
    pub bound: u32,
    /// The instructions.
    pub code: Vec<Instr>,
    /// `(first pc, source line)` pairs in pc order: the line of every
    /// instruction, for faults, the disassembler and the debugger. Debug
    /// information: empty in a stripped module.
    pub lines: Vec<(u32, u32)>,
    /// The named locals and parameters and where each is in scope, for the
    /// debugger. Debug information: empty in a stripped module.
    pub locals: Vec<Local>,
}

/// A local variable or parameter as the debugger names it: the register
/// that holds it while the instructions `from..to` run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Local {
    /// Its name in the source.
    pub name: String,
    /// The register that holds it.
    pub reg: u16,
    /// Its type, for showing its value.
    pub ty: Type,
    /// The first instruction it is in scope at.
    pub from: u32,
    /// One past the last.
    pub to: u32,
}

impl Func {
    /// The source line of the instruction at `pc`, if known.
    pub fn line_at(&self, pc: usize) -> Option<u32> {
        let i = self
            .lines
            .partition_point(|&(start, _)| start as usize <= pc);
        i.checked_sub(1).map(|i| self.lines[i].1)
    }

    /// The locals in scope at `pc`, in the order they were declared.
    pub fn locals_at(&self, pc: usize) -> impl Iterator<Item = &Local> {
        self.locals
            .iter()
            .filter(move |l| (l.from as usize..l.to as usize).contains(&pc))
    }

    /// Whether it carries debug information (line tables or locals).
    pub fn has_debug_info(&self) -> bool {
        !self.lines.is_empty() || !self.locals.is_empty()
    }
}

/// A sensor channel the host latches each tick.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorDef {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: Type,
}

/// A host function the module imports.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternDef {
    /// Its name, which the host links by.
    pub name: String,
    /// Its parameter types.
    pub params: Vec<Type>,
    /// Its return type.
    pub ret: Type,
    /// Whether calls come back to the host as tickets.
    pub is_async: bool,
}

/// A stdlib native the module imports, by name and signature, so that a
/// module built against another stdlib fails to load instead of calling
/// the wrong thing.
#[derive(Clone, Debug, PartialEq)]
pub struct NativeImport {
    /// Its name in the stdlib.
    pub name: String,
    /// Its parameter types.
    pub params: Vec<Type>,
    /// Its return type.
    pub ret: Type,
    /// For `log`, the only variadic native: unused (the `Log` instruction
    /// carries its count); otherwise the fixed parameter types above.
    pub variadic: bool,
}

/// A global variable and its initial value.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalDef {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: Type,
    /// Its value before the first tick.
    pub init: Const,
}

/// What makes an event occur, besides `emit` and the host.
#[derive(Clone, Debug, PartialEq)]
pub enum EventSource {
    /// A detector function, run when one of `inputs` (sensor indices)
    /// changed, and on the first tick.
    Detector {
        /// The detector, by function index.
        func: u32,
        /// The sensors it reads, by index.
        inputs: Vec<u32>,
    },
    /// Every `period` microseconds of virtual time, first at `t = period`.
    Every {
        /// The period, in microseconds.
        period_us: i64,
    },
    /// Every `period` microseconds, aligned to the clock: at the times of
    /// day `from + k × period` (`every 15min from 00:00`), the first at or
    /// after the run's start.
    EveryFrom {
        /// The period, in microseconds.
        period_us: i64,
        /// The time of day it is aligned to, in microseconds.
        from_us: i64,
    },
    /// Once a day at this time of day (microseconds since midnight).
    At {
        /// The time of day, in microseconds since midnight.
        time_us: i64,
    },
    /// Only `emit`, the host, or (for `@Fault`) the runtime.
    None,
}

/// Event 0 of every module: the runtime's `@Fault(behaviour, message)`.
pub const FAULT_EVENT: u32 = 0;

/// An event (`@Name`).
#[derive(Clone, Debug, PartialEq)]
pub struct EventDef {
    /// Its name, without the `@`.
    pub name: String,
    /// The values it carries, with their names.
    pub outputs: Vec<(String, Type)>,
    /// What makes it occur.
    pub source: EventSource,
}

impl EventDef {
    /// `@Fault`, event [`FAULT_EVENT`] of every module: raised by the
    /// runtime with the faulting behaviour's name and the message.
    pub fn fault() -> EventDef {
        EventDef {
            name: "Fault".into(),
            outputs: vec![
                ("behaviour".into(), crate::Type::String),
                ("message".into(), crate::Type::String),
            ],
            source: EventSource::None,
        }
    }
}

/// Which hook: the one name for it from the compiler's tree to the trace.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HookKind {
    /// `on suspend`.
    Suspend,
    /// `on resume`.
    Resume,
    /// `on quit`.
    Quit,
}

impl HookKind {
    /// The source's and the trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            HookKind::Suspend => "suspend",
            HookKind::Resume => "resume",
            HookKind::Quit => "quit",
        }
    }
}

impl Hooks {
    /// The function of hook `kind`, if the behaviour has one.
    pub fn get(&self, kind: HookKind) -> Option<u32> {
        match kind {
            HookKind::Suspend => self.on_suspend,
            HookKind::Resume => self.on_resume,
            HookKind::Quit => self.on_quit,
        }
    }
}

/// The hooks of a behaviour, by function index.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Hooks {
    /// `on suspend`.
    pub on_suspend: Option<u32>,
    /// `on resume`.
    pub on_resume: Option<u32>,
    /// `on quit`.
    pub on_quit: Option<u32>,
}

/// A behaviour (`$Name`).
#[derive(Clone, Debug, PartialEq)]
pub struct BehaviourDef {
    /// Its name, without the `$`.
    pub name: String,
    /// Its parameters, with their names.
    pub params: Vec<(String, Type)>,
    /// Resources it needs to run, by index.
    pub uses: Vec<u32>,
    /// Its main body.
    pub body: u32,
    /// Its hooks.
    pub hooks: Hooks,
    /// `$B[n]`: up to `n` instances live at once, each its own thread and
    /// its own slot ([`Module::slot`]); 0 for a behaviour declared without
    /// a bound, which is one behaviour, as in the paper (a join of a live
    /// one adopts it).
    pub instances: u16,
}

impl BehaviourDef {
    /// How many runtime slots it has: its instance bound, or one.
    pub fn slots(&self) -> u16 {
        self.instances.max(1)
    }
}

/// What happens to an occurrence of a rule's event that finds every
/// activation it may have live (semantics §2.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Overflow {
    /// It is dropped (`ignored_live`), counted and traced: the default.
    #[default]
    Drop,
    /// Up to `n` are held, in order, and offered when an activation ends.
    Queue(u16),
    /// One is held; a newer one replaces it (the older is dropped, traced).
    Latest,
}

/// One handler of a rule: index 0 is the top handler, the others are
/// nested, in preorder, each after its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct HandlerDef {
    /// The event it handles, by index.
    pub event: u32,
    /// The handler it is nested in, by index in the rule (`None` for the
    /// top handler).
    pub parent: Option<u32>,
    /// The handler's function: parameters are the bindings (the event's
    /// first values); it returns 1 if its guard passed.
    pub func: u32,
}

/// A rule (`#(…) @Event { … }`).
#[derive(Clone, Debug, PartialEq)]
pub struct RuleDef {
    /// Priority level: higher dispatches and runs first.
    pub level: u32,
    /// Rules this one preempts while live (`>>`), by index.
    pub preempts: Vec<u32>,
    /// Its handlers in pre-order: the top handler first.
    pub handlers: Vec<HandlerDef>,
    /// How many activations it may have live at once (`parallel(n)`); 1
    /// unless declared. More than one only for a rule with no nested
    /// handler.
    pub parallel: u16,
    /// What happens to an occurrence that finds `parallel` live.
    pub overflow: Overflow,
}

/// A whole compiled program.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Module {
    /// The source file name, for messages.
    pub source_name: String,
    /// For a program of several files (`import`): each file's name and the
    /// line of the joined source it starts on, in order. Line tables count
    /// lines of the joined source; this maps them back. Empty for one file.
    pub files: Vec<(String, u32)>,
    /// Records, lists and enums, referred to by [`Type`]'s composite
    /// variants; each entry refers only to entries before it.
    pub types: Vec<crate::TypeDef>,
    /// The constant pool.
    pub consts: Vec<Const>,
    /// Every code object.
    pub funcs: Vec<Func>,
    /// The stdlib natives it imports.
    pub natives: Vec<NativeImport>,
    /// The host functions it imports.
    pub externs: Vec<ExternDef>,
    /// Its sensors.
    pub sensors: Vec<SensorDef>,
    /// Its resources, by name.
    pub resources: Vec<String>,
    /// Its globals.
    pub globals: Vec<GlobalDef>,
    /// Event [`FAULT_EVENT`] is always [`EventDef::fault`].
    pub events: Vec<EventDef>,
    /// Its behaviours.
    pub behaviours: Vec<BehaviourDef>,
    /// Its rules.
    pub rules: Vec<RuleDef>,
    /// Slots of `when` edge state.
    pub sites: u32,
}

/// Behaviour slots: a VM keeps one behaviour per slot. Slot `b` is
/// instance 0 of behaviour `b`, so a module without instance bounds has
/// exactly its behaviours as slots; the other instances of instanced
/// behaviours follow, behaviour by behaviour in declaration order.
impl Module {
    /// Leaves out the debug information (`rpl build --strip`): every line
    /// table and every local. Faults then name no line.
    pub fn strip(&mut self) {
        for f in &mut self.funcs {
            f.lines = Vec::new();
            f.locals = Vec::new();
        }
    }

    /// How many behaviour slots a VM of this module has.
    pub fn behaviour_slots(&self) -> usize {
        self.behaviours.len()
            + self
                .behaviours
                .iter()
                .map(|b| b.slots() as usize - 1)
                .sum::<usize>()
    }

    /// The slot of instance `k` of behaviour `b`.
    pub fn slot(&self, b: u32, k: u16) -> Option<u32> {
        let def = self.behaviours.get(b as usize)?;
        if k >= def.slots() {
            return None;
        }
        if k == 0 {
            return Some(b);
        }
        let before: usize = self.behaviours[..b as usize]
            .iter()
            .map(|d| d.slots() as usize - 1)
            .sum();
        Some((self.behaviours.len() + before + k as usize - 1) as u32)
    }

    /// The behaviour and instance of slot `slot`.
    pub fn instance_of(&self, slot: u32) -> Option<(u32, u16)> {
        let n = self.behaviours.len();
        if (slot as usize) < n {
            return Some((slot, 0));
        }
        let mut at = slot as usize - n;
        for (b, d) in self.behaviours.iter().enumerate() {
            let extra = d.slots() as usize - 1;
            if at < extra {
                return Some((b as u32, at as u16 + 1));
            }
            at -= extra;
        }
        None
    }

    /// The behaviour slot `slot` is an instance of.
    pub fn slot_def(&self, slot: u32) -> Option<&BehaviourDef> {
        self.instance_of(slot)
            .and_then(|(b, _)| self.behaviours.get(b as usize))
    }

    /// Slot `slot`'s name as traces write it: `Go`, or `Go#3` for instance
    /// 3 of an instanced behaviour (instance 0 too is `Go#0`).
    pub fn slot_name(&self, slot: u32) -> alloc::borrow::Cow<'_, str> {
        use alloc::borrow::Cow;
        match self.instance_of(slot) {
            Some((b, k)) => {
                let d = &self.behaviours[b as usize];
                if d.instances == 0 {
                    Cow::Borrowed(d.name.as_str())
                } else {
                    Cow::Owned(format!("{}#{k}", d.name))
                }
            }
            None => Cow::Borrowed("?"),
        }
    }

    /// The file and the line in it of line `line` of the joined source:
    /// `None` for a program of one file (whose lines are its own).
    pub fn file_line(&self, line: u32) -> Option<(&str, u32)> {
        let i = self.files.partition_point(|f| f.1 <= line).checked_sub(1)?;
        let (name, first) = &self.files[i];
        Some((name.as_str(), line - first + 1))
    }

    /// The types of event `e`'s values, in order (none for an index out
    /// of range): how its arguments are written and shown.
    pub fn event_types(&self, e: EventId) -> Vec<Type> {
        self.events
            .get(e.ix())
            .map_or(Vec::new(), |d| d.outputs.iter().map(|o| o.1).collect())
    }

    /// The event named `name`.
    pub fn event(&self, name: &str) -> Option<EventId> {
        row(self.events.iter().map(|e| &e.name), name).map(EventId)
    }

    /// The behaviour named `name`.
    /// `Go#3` names instance 3 of an instanced behaviour by its slot; `Go`
    /// names the behaviour (and its instance 0).
    pub fn behaviour(&self, name: &str) -> Option<BehId> {
        if let Some((n, k)) = name.split_once('#') {
            let b = row(self.behaviours.iter().map(|b| &b.name), n)?;
            if self.behaviours[b as usize].instances == 0 {
                return None;
            }
            return self.slot(b, k.parse().ok()?).map(BehId);
        }
        row(self.behaviours.iter().map(|b| &b.name), name).map(BehId)
    }

    /// The function named `name`.
    pub fn func(&self, name: &str) -> Option<FuncId> {
        row(self.funcs.iter().map(|f| &f.name), name).map(FuncId)
    }

    /// The sensor named `name`.
    pub fn sensor(&self, name: &str) -> Option<SensorId> {
        row(self.sensors.iter().map(|s| &s.name), name).map(SensorId)
    }

    /// The global (`var` or `const`) named `name`.
    pub fn global(&self, name: &str) -> Option<GlobalId> {
        row(self.globals.iter().map(|g| &g.name), name).map(GlobalId)
    }

    /// The extern named `name`.
    pub fn extern_fn(&self, name: &str) -> Option<ExternId> {
        row(self.externs.iter().map(|x| &x.name), name).map(ExternId)
    }
}

/// The row of the first of `names` that is `name`.
fn row<'a>(mut names: impl Iterator<Item = &'a String>, name: &str) -> Option<u32> {
    names.position(|n| n == name).map(|i| i as u32)
}

#[cfg(test)]
mod slot_tests {
    use super::*;

    fn behaviour(name: &str, instances: u16) -> BehaviourDef {
        BehaviourDef {
            name: name.into(),
            params: vec![],
            uses: vec![],
            body: 0,
            hooks: Hooks::default(),
            instances,
        }
    }

    /// Instance 0 keeps its behaviour's index; the other instances follow
    /// all the behaviours, behaviour by behaviour; every slot maps back.
    #[test]
    fn slots_are_laid_out_and_named_one_way() {
        let m = Module {
            behaviours: vec![behaviour("A", 0), behaviour("Go", 3), behaviour("B", 2)],
            ..Module::default()
        };
        assert_eq!(m.behaviour_slots(), 3 + 2 + 1);
        assert_eq!(m.slot(0, 0), Some(0));
        assert_eq!(m.slot(0, 1), None, "A has one slot");
        assert_eq!(
            (m.slot(1, 0), m.slot(1, 1), m.slot(1, 2)),
            (Some(1), Some(3), Some(4))
        );
        assert_eq!(m.slot(1, 3), None);
        assert_eq!((m.slot(2, 0), m.slot(2, 1)), (Some(2), Some(5)));
        for s in 0..m.behaviour_slots() as u32 {
            let (b, k) = m.instance_of(s).expect("a slot");
            assert_eq!(m.slot(b, k), Some(s));
        }
        assert_eq!(m.instance_of(6), None);
        assert_eq!(m.slot_name(0), "A");
        assert_eq!(m.slot_name(1), "Go#0");
        assert_eq!(m.slot_name(4), "Go#2");
        assert_eq!(m.slot_name(5), "B#1");
        assert_eq!(m.behaviour("Go#2").map(|b| b.0), Some(4));
        assert_eq!(m.behaviour("Go"), Some(BehId(1)));
        assert_eq!(m.behaviour("A#0"), None);
        assert_eq!(m.behaviour("Go#x"), None);
    }
}
