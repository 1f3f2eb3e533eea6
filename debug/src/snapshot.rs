//! What a position shows: a copy of the VM's state there, by name.

use crate::position::Pos;
use rpl_bytecode::ids::{BehId, GlobalId, ResourceId, RuleId, SensorId};
use rpl_bytecode::{Module, Type, TypeDef, Value};
use rpl_vm::probe::Runner;
use rpl_vm::{Thread, Vm};

/// A named value and its type.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Its name (`x`, a field's name, `[2]` for an element).
    pub name: String,
    /// Its type.
    pub ty: Type,
    /// Its value.
    pub value: Value,
}

impl Var {
    /// The value as RPL writes it (a string in quotes, so that the empty
    /// one shows).
    pub fn show(&self, m: &Module) -> String {
        match &self.value {
            Value::Str(t) if self.ty == Type::String => format!("{:?}", t.as_str()),
            v => v.display_in(self.ty, &m.types).to_string(),
        }
    }

    /// A record's fields, a list's elements or a map's entries by key;
    /// none for a scalar.
    pub fn children(&self, m: &Module) -> Vec<Var> {
        let Value::Agg(a) = &self.value else {
            return Vec::new();
        };
        let def = self.ty.def().and_then(|d| m.types.get(d as usize));
        match def {
            Some(TypeDef::Record { fields, .. }) => fields
                .iter()
                .zip(a.items())
                .map(|((name, ty), v)| Var {
                    name: name.clone(),
                    ty: *ty,
                    value: v.clone(),
                })
                .collect(),
            Some(TypeDef::List { elem, .. }) => a
                .items()
                .iter()
                .enumerate()
                .map(|(i, v)| Var {
                    name: format!("[{i}]"),
                    ty: *elem,
                    value: v.clone(),
                })
                .collect(),
            Some(TypeDef::Map { pair, .. }) => {
                let Some(TypeDef::Record { fields, .. }) = m.types.get(*pair as usize) else {
                    return Vec::new();
                };
                let (kt, vt) = (fields[0].1, fields[1].1);
                a.items()
                    .iter()
                    .filter_map(|p| match p {
                        Value::Agg(kv) if kv.items().len() == 2 => Some(Var {
                            name: format!("[{}]", kv.items()[0].display_in(kt, &m.types)),
                            ty: vt,
                            value: kv.items()[1].clone(),
                        }),
                        _ => None,
                    })
                    .collect()
            }
            _ => Vec::new(),
        }
    }
}

/// One frame of a thread.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSnap {
    /// Its function, by index.
    pub func: u32,
    /// The function's name (`$Patrol`, `fib`, `#0.0@BatteryLow`).
    pub name: String,
    /// Its instruction.
    pub pc: u32,
    /// The source file and the line in it (0: a line of no source).
    pub file: String,
    /// The line in `file`.
    pub line: u32,
    /// The line in the program's joined source.
    pub joined: u32,
    /// The locals and parameters in scope, in declaration order.
    pub locals: Vec<Var>,
}

/// A green thread: a behaviour's, or the bounded code outside them.
#[derive(Clone, Debug, PartialEq)]
pub struct ThreadSnap {
    /// Whose code it runs.
    pub who: Runner,
    /// `$Patrol`, `Go#2`, or `rules` for the bounded code.
    pub name: String,
    /// The behaviour's state as the trace names it (`running`, …).
    pub state: &'static str,
    /// Its frames, innermost first.
    pub frames: Vec<FrameSnap>,
}

/// A rule, and whether an activation of it is live.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleSnap {
    /// `#2 @BatteryLow`.
    pub name: String,
    /// Whether it has a live activation.
    pub live: bool,
    /// Its handlers, the top one first: `@E` indented by nesting depth.
    pub handlers: Vec<String>,
}

/// Everything a position shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Where.
    pub pos: Pos,
    /// Virtual time since tick 0, in microseconds.
    pub now_us: i64,
    /// Who was running, paused before the instruction at `pos`; `None`
    /// at a tick's start.
    pub running: Option<Runner>,
    /// The running thread first, then every live behaviour's.
    pub threads: Vec<ThreadSnap>,
    /// The globals.
    pub globals: Vec<Var>,
    /// The sensors, as latched.
    pub sensors: Vec<Var>,
    /// The rules.
    pub rules: Vec<RuleSnap>,
    /// Each resource and who holds it.
    pub resources: Vec<(String, Option<String>)>,
    /// The event records of the tick (JSON lines, from the record).
    pub events: Vec<String>,
}

/// The file and line of a joined line: the program's own file for a
/// program of one file.
pub fn file_line(m: &Module, joined: u32) -> (String, u32) {
    match m.file_line(joined) {
        Some((f, l)) => (f.to_owned(), l),
        None => (m.source_name.clone(), joined),
    }
}

/// The frames of `thread`, innermost first. `running`: the thread is
/// paused before its top frame's instruction; otherwise the top frame is
/// past the instruction that stopped it (a `wait`, a call), which is
/// the one shown.
pub fn frames(m: &Module, thread: &Thread, running: bool) -> Vec<FrameSnap> {
    let views: Vec<_> = thread.frames().collect();
    let n = views.len();
    let mut out: Vec<FrameSnap> = views
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let top = i + 1 == n;
            let pc = if top && !running {
                f.pc.saturating_sub(1)
            } else {
                f.pc
            };
            let func = &m.funcs[f.func as usize];
            let joined = func.line_at(pc as usize).unwrap_or(0);
            let (file, line) = file_line(m, joined);
            let locals = func
                .locals_at(pc as usize)
                .filter_map(|l| {
                    Some(Var {
                        name: l.name.clone(),
                        ty: l.ty,
                        value: f.regs.get(l.reg as usize)?.clone(),
                    })
                })
                .collect();
            FrameSnap {
                func: f.func,
                name: func.name.clone(),
                pc,
                file,
                line,
                joined,
                locals,
            }
        })
        .collect();
    out.reverse();
    out
}

impl Snapshot {
    /// The VM as it is: between ticks (`running: None`) or paused in
    /// `running`'s run. `events`: the tick's event records.
    pub fn capture(
        vm: &Vm,
        pos: Pos,
        running: Option<(Runner, &Thread)>,
        events: Vec<String>,
    ) -> Snapshot {
        let m = vm.module();
        let mut threads = Vec::new();
        if let Some((who, t)) = running {
            let name = match who {
                Runner::Behaviour(b) => m.slot_name(b).into_owned(),
                Runner::Bounded => "rules".to_owned(),
            };
            let state = match who {
                Runner::Behaviour(b) => vm.state(BehId(b)).name(),
                Runner::Bounded => "running",
            };
            threads.push(ThreadSnap {
                who,
                name,
                state,
                frames: frames(m, t, true),
            });
        }
        let slots: u32 = m.behaviours.iter().map(|d| u32::from(d.slots())).sum();
        for b in 0..slots {
            if running.is_some_and(|(w, _)| w == Runner::Behaviour(b)) {
                continue;
            }
            let Some(t) = vm.thread(BehId(b)) else {
                continue;
            };
            threads.push(ThreadSnap {
                who: Runner::Behaviour(b),
                name: m.slot_name(b).into_owned(),
                state: vm.state(BehId(b)).name(),
                frames: frames(m, t, false),
            });
        }
        let globals = m
            .globals
            .iter()
            .enumerate()
            .filter_map(|(i, g)| {
                Some(Var {
                    name: g.name.clone(),
                    ty: g.ty,
                    value: vm.global(GlobalId(i as u32))?.clone(),
                })
            })
            .collect();
        let sensors = m
            .sensors
            .iter()
            .enumerate()
            .filter_map(|(i, s)| {
                Some(Var {
                    name: s.name.clone(),
                    ty: s.ty,
                    value: vm.sensor_value(SensorId(i as u32))?.clone(),
                })
            })
            .collect();
        let rules = m
            .rules
            .iter()
            .enumerate()
            .map(|(r, def)| {
                let event = |h: &rpl_bytecode::module::HandlerDef| {
                    m.events
                        .get(h.event as usize)
                        .map_or("?", |e| e.name.as_str())
                };
                let top = def.handlers.first().map_or("?", event);
                let depth = |mut h: usize| {
                    let mut d = 0;
                    while let Some(p) = def.handlers.get(h).and_then(|x| x.parent) {
                        d += 1;
                        h = p as usize;
                    }
                    d
                };
                RuleSnap {
                    name: format!("#{r} @{top}"),
                    live: vm.rule_live(RuleId(r as u32)),
                    handlers: def
                        .handlers
                        .iter()
                        .enumerate()
                        .map(|(i, h)| format!("{}@{}", "  ".repeat(depth(i)), event(h)))
                        .collect(),
                }
            })
            .collect();
        let resources = m
            .resources
            .iter()
            .enumerate()
            .map(|(i, r)| {
                (
                    r.clone(),
                    vm.holder(ResourceId(i as u32))
                        .map(|b| m.slot_name(b.0).into_owned()),
                )
            })
            .collect();
        Snapshot {
            pos,
            now_us: pos.tick as i64 * vm.config().period_us,
            running: running.map(|(w, _)| w),
            threads,
            globals,
            sensors,
            rules,
            resources,
            events,
        }
    }

    /// The thread `who`, if it is live.
    pub fn thread(&self, who: Runner) -> Option<&ThreadSnap> {
        self.threads.iter().find(|t| t.who == who)
    }
}
