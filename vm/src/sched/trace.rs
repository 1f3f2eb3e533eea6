//! Trace records and their JSON Lines form (design brief §5).
//!
//! Every record has `tick`, `t_ms` and `kind`. Records hold indices, not
//! names, so that recording one allocates nothing but its argument values;
//! [`Record::to_json`] names them from the module. Only `tick_stats` may
//! carry host timings; every other record is deterministic.
#[allow(unused_imports)]
use crate::prelude::*;

use core::fmt::Write;
use rpl_bytecode::{Module, Type, TypeDef, Value};

/// A behaviour's state, as the trace names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    /// Never joined.
    Inactive,
    /// Runnable: it runs when its turn comes.
    Running,
    /// Blocked on `wait`, `wait until` or an async call.
    Waiting,
    /// Held by `suspend` until a `resume`.
    Suspended,
    /// Held by a `>>` rule or a resource another behaviour holds.
    Preempted,
    /// Its body ended.
    Finished,
    /// Ended by `quit` (or the `quit` half of `restart`).
    Quit,
    /// Ended by a fault.
    Faulted,
}

impl State {
    /// The trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            State::Inactive => "inactive",
            State::Running => "running",
            State::Waiting => "waiting",
            State::Suspended => "suspended",
            State::Preempted => "preempted",
            State::Finished => "finished",
            State::Quit => "quit",
            State::Faulted => "faulted",
        }
    }

    /// Whether the behaviour exists (it has been joined and not ended).
    pub fn is_live(self) -> bool {
        matches!(
            self,
            State::Running | State::Waiting | State::Suspended | State::Preempted
        )
    }
}

/// Where an event occurrence came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// `emit` by a behaviour (or a hook or rule), last tick.
    Emit,
    /// Injected by the host.
    Host,
    /// An `every` or `at` timer.
    Timer,
    /// Its detector fired on this tick's inputs.
    Detector,
    /// The runtime (`@Fault`).
    Runtime,
}

impl Source {
    /// The trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            Source::Emit => "emit",
            Source::Host => "host",
            Source::Timer => "timer",
            Source::Detector => "detector",
            Source::Runtime => "runtime",
        }
    }
}

/// What a rule did with an occurrence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RuleAction {
    /// The top handler ran: the rule is live.
    Activated,
    /// A nested handler ran and became the current path.
    Entered,
    /// The rule's own event occurred while it was live.
    IgnoredLive,
    /// A `when` guard was false.
    GuardFailed,
    /// The handler faulted.
    Faulted,
    /// Nothing holds the activation any more: its handlers are disarmed.
    Ended,
    /// The rule handles the event only in a nested handler, and none of
    /// those is armed (no live activation, or not on its current path).
    NotArmed,
    /// The rule's own event occurred with every activation it may have
    /// live, and was held for later (`queue(n)`, `latest`).
    Queued,
    /// As `Queued`, but the queue was full: the occurrence is dropped.
    QueueFull,
    /// A held occurrence was replaced by a newer one (`latest`) and is
    /// dropped.
    Superseded,
    /// A held occurrence is offered to the rule now that it has room; an
    /// `activated` or `guard_failed` record follows.
    Released,
}

impl RuleAction {
    /// Every action, in declaration order (`rpl test` checks records by
    /// these names).
    pub const ALL: [RuleAction; 11] = [
        RuleAction::Activated,
        RuleAction::Entered,
        RuleAction::IgnoredLive,
        RuleAction::GuardFailed,
        RuleAction::Faulted,
        RuleAction::Ended,
        RuleAction::NotArmed,
        RuleAction::Queued,
        RuleAction::QueueFull,
        RuleAction::Superseded,
        RuleAction::Released,
    ];

    /// Whether it is about a held occurrence, whose record gives the
    /// occurrence's values.
    pub fn is_held(self) -> bool {
        matches!(
            self,
            RuleAction::Queued
                | RuleAction::QueueFull
                | RuleAction::Superseded
                | RuleAction::Released
        )
    }

    /// The trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            RuleAction::Activated => "activated",
            RuleAction::Entered => "entered",
            RuleAction::IgnoredLive => "ignored_live",
            RuleAction::GuardFailed => "guard_failed",
            RuleAction::Faulted => "faulted",
            RuleAction::Ended => "ended",
            RuleAction::NotArmed => "not_armed",
            RuleAction::Queued => "queued",
            RuleAction::QueueFull => "queue_full",
            RuleAction::Superseded => "superseded",
            RuleAction::Released => "released",
        }
    }
}

/// Why a behaviour changed state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Reason {
    /// Joined by a rule's handler.
    Join {
        /// The rule, by index.
        rule: u32,
    },
    /// Suspended by a rule's handler.
    Suspend {
        /// The rule, by index.
        rule: u32,
    },
    /// Resumed by a rule's handler.
    Resume {
        /// The rule, by index.
        rule: u32,
    },
    /// Quit by a rule's handler.
    Quit {
        /// The rule, by index.
        rule: u32,
    },
    /// A resource it uses is held by `holder`, which goes first.
    Resource {
        /// The resource, by index.
        resource: u32,
        /// The behaviour holding it, by index.
        holder: u32,
    },
    /// A resource it was waiting for came back.
    ResourceBack,
    /// Preempted by a live `>>` rule.
    PreemptedBy {
        /// The preempting rule, by index.
        rule: u32,
    },
    /// The preempting rule's activation ended.
    PreemptionEnded,
    /// `wait d`.
    Wait,
    /// `wait until` whose condition was false.
    WaitUntil,
    /// An async extern call.
    Async,
    /// Its `wait` or `wait until` is over.
    Woke,
    /// Its async call completed.
    Completed,
    /// Its async call passed its deadline (`within`) and was cancelled.
    TimedOut,
    /// Its body ended.
    Finished,
    /// It faulted.
    Fault,
}

/// What happened, besides when.
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    /// An occurrence dispatched this tick.
    Event {
        /// The event, by index.
        event: u32,
        /// Its values.
        args: Vec<Value>,
        /// Where it came from.
        source: Source,
        /// Occurrences that fell due in this tick and are dispatched as
        /// this one (more than 1 only for an `every` shorter than the
        /// period).
        count: u32,
    },
    /// What a rule did with an occurrence.
    Rule {
        /// The rule, by index.
        rule: u32,
        /// The handler, by pre-order index in the rule.
        handler: u32,
        /// The event, by index.
        event: u32,
        /// What it did.
        action: RuleAction,
        /// The activation's slot, for a rule of several (`parallel(n)`):
        /// the trace names it as `activation` only for such a rule.
        slot: u16,
        /// The occurrence's values, on the records of a held one
        /// (`queued`, `queue_full`, `superseded`, `released`), so that
        /// each says which occurrence it is about; empty on the others.
        args: Vec<Value>,
    },
    /// A behaviour operation a handler asked for.
    Op {
        /// `join`, `suspend`, `resume`, `quit` or `restart`.
        op: &'static str,
        /// The behaviour, by index.
        behaviour: u32,
        /// The rule, by index.
        rule: u32,
        /// Whether it changed anything.
        applied: bool,
        /// A join of a behaviour live for another activation: it now
        /// belongs to both.
        adopted: bool,
        /// A join of an instanced behaviour refused because every instance
        /// was live (counted in `Counters::refused`).
        full: bool,
        /// The arguments of a `join` or `restart` (empty for the others).
        args: Vec<Value>,
    },
    /// A behaviour changed state.
    State {
        /// The behaviour, by index.
        behaviour: u32,
        /// Its state before.
        from: State,
        /// Its state after.
        to: State,
        /// Why.
        reason: Reason,
    },
    /// An extern call; `hook` when a hook made it.
    Call {
        /// The calling behaviour, by index.
        behaviour: u32,
        /// The extern, by index.
        ext: u32,
        /// Its arguments.
        args: Vec<Value>,
        /// The async call's ticket, for an async extern.
        ticket: Option<u64>,
        /// Whether a hook made it.
        hook: bool,
        /// When a rule's handler made it (`behaviour` is then `u32::MAX`):
        /// the rule and the handler, by pre-order index.
        handler: Option<(u32, u32)>,
    },
    /// A `log(...)` line.
    Log {
        /// The behaviour that logged it, when a behaviour did.
        behaviour: Option<u32>,
        /// When a rule's handler logged it: the rule and the handler.
        handler: Option<(u32, u32)>,
        /// Whether a hook logged it.
        hook: bool,
        /// The line.
        text: String,
    },
    /// A fault ended a thread.
    Fault {
        /// The behaviour, `@Event` (a detector) or `#rule @Event` (a
        /// handler) that faulted.
        who: String,
        /// What went wrong, and where.
        message: String,
        /// `@Fault` was not raised for it: the tick's event queue was full
        /// (a fault in a `@Fault` handler is never raised, and says so by
        /// its handler's name, not here).
        dropped: bool,
    },
    /// `emit E(…)`, at the moment of the emit (the occurrence itself is
    /// dispatched, as an `Event`, at the next tick).
    Emit {
        /// The event, by index.
        event: u32,
        /// Its values.
        args: Vec<Value>,
        /// The behaviour that emitted it, when a behaviour did.
        behaviour: Option<u32>,
        /// When a rule's handler emitted it: the rule and the handler.
        handler: Option<(u32, u32)>,
        /// Whether a hook emitted it.
        hook: bool,
    },
    /// A hook ran (its calls follow, marked `hook`).
    Hook {
        /// The behaviour, by index.
        behaviour: u32,
        /// Which hook.
        hook: HookKind,
    },
    /// An async call in flight was paused, resumed or cancelled with its
    /// behaviour: the host should stop, restart or abandon the action.
    Ticket {
        /// The behaviour, by index.
        behaviour: u32,
        /// The async call.
        ticket: u64,
        /// What became of it.
        action: TicketAction,
    },
    /// A behaviour the budget skipped, or one that spent its whole slice,
    /// for `ticks` consecutive ticks (written at 1, 10, 100, … ticks
    /// skipped, and at 10, 100, 1000, … ticks of spent slices).
    Budget {
        /// The behaviour, by index.
        behaviour: u32,
        /// Skipped, or its slice spent.
        what: BudgetWhat,
        /// For how many consecutive ticks.
        ticks: u64,
    },
    /// The tick's counters (with `Config::tick_stats`).
    TickStats {
        /// Behaviour instructions run.
        instructions: u64,
        /// Detector, handler and hook instructions run.
        bounded_instructions: u64,
        /// Behaviour instructions left of the budget.
        budget_left: u64,
        /// Behaviour threads that ran.
        threads_run: u32,
        /// Runnable behaviours the budget skipped.
        skipped: u32,
    },
}

impl Body {
    /// Whether a [`crate::Trace::Essential`] trace keeps it: it reports a
    /// fault, a loss or the program's own output, or the host asked for
    /// it (`tick_stats`).
    pub fn essential(&self) -> bool {
        match self {
            Body::Fault { .. }
            | Body::Log { .. }
            | Body::Budget { .. }
            | Body::TickStats { .. } => true,
            Body::Rule { action, .. } => matches!(
                action,
                RuleAction::IgnoredLive
                    | RuleAction::NotArmed
                    | RuleAction::Faulted
                    | RuleAction::QueueFull
                    | RuleAction::Superseded
            ),
            // A join refused at the instance bound is a loss.
            Body::Op { full, .. } => *full,
            Body::Event { .. }
            | Body::State { .. }
            | Body::Call { .. }
            | Body::Emit { .. }
            | Body::Hook { .. }
            | Body::Ticket { .. } => false,
        }
    }
}

/// Which hook ran (one type with the compiler's).
pub use rpl_bytecode::module::HookKind;

/// What became of an async call in flight.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TicketAction {
    /// Its behaviour was suspended or preempted: hold the action.
    Paused,
    /// Its behaviour continues: carry on.
    Resumed,
    /// Its behaviour ended: abandon the action.
    Cancelled,
    /// Its deadline (`within`) passed first: abandon the action.
    TimedOut,
}

impl TicketAction {
    /// Every action, in declaration order.
    pub const ALL: [TicketAction; 4] = [
        TicketAction::Paused,
        TicketAction::Resumed,
        TicketAction::Cancelled,
        TicketAction::TimedOut,
    ];

    /// The trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            TicketAction::Paused => "paused",
            TicketAction::Resumed => "resumed",
            TicketAction::Cancelled => "cancelled",
            TicketAction::TimedOut => "timed out",
        }
    }
}

/// Which budget record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetWhat {
    /// Runnable, but the tick's budget ran out before its turn.
    Skipped,
    /// Ran until its slice was spent.
    SliceSpent,
}

impl BudgetWhat {
    /// The trace's name for it.
    pub fn name(self) -> &'static str {
        match self {
            BudgetWhat::Skipped => "skipped",
            BudgetWhat::SliceSpent => "slice_spent",
        }
    }
}

/// One trace record.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// The tick it happened in.
    pub tick: u64,
    /// Virtual time since tick 0, in microseconds.
    pub t_us: i64,
    /// The run's period is not a whole number of milliseconds: `t_ms` is
    /// written with three decimals on every record, so that a reader sees
    /// one number format for the whole run.
    pub ms_decimals: bool,
    /// What happened.
    pub body: Body,
}

impl Record {
    /// The `kind` field.
    pub fn kind(&self) -> &'static str {
        match self.body {
            Body::Event { .. } => "event",
            Body::Rule { .. } => "rule",
            Body::Op { .. } => "op",
            Body::State { .. } => "state",
            Body::Call { .. } | Body::Log { .. } => "call",
            Body::Fault { .. } => "fault",
            Body::Hook { .. } => "hook",
            Body::Emit { .. } => "emit",
            Body::Ticket { .. } => "ticket",
            Body::Budget { .. } => "budget",
            Body::TickStats { .. } => "tick_stats",
        }
    }

    /// The record as one line of JSON (no newline).
    pub fn to_json(&self, m: &Module) -> String {
        let mut o = String::with_capacity(96);
        o.push_str("{\"tick\":");
        let _ = write!(o, "{}", self.tick);
        o.push_str(",\"t_ms\":");
        write_ms(&mut o, self.t_us, self.ms_decimals);
        let _ = write!(o, ",\"kind\":\"{}\"", self.kind());
        // A slot's name: `Go`, or `Go#3` for an instance.
        let beh = |b: u32| m.slot_name(b);
        let ev = |e: u32| m.events.get(e as usize).map_or("?", |x| x.name.as_str());
        match &self.body {
            Body::Event {
                event,
                args,
                source,
                count,
            } => {
                event_and_args(&mut o, m, *event, args);
                field(&mut o, "source", source.name());
                if *count != 1 {
                    let _ = write!(o, ",\"count\":{count}");
                }
            }
            Body::Rule {
                rule,
                handler,
                event,
                action,
                slot,
                args,
            } => {
                let _ = write!(o, ",\"rule\":{rule},\"handler\":{handler}");
                if action.is_held() {
                    event_and_args(&mut o, m, *event, args);
                } else {
                    field(&mut o, "event", ev(*event));
                }
                field(&mut o, "action", action.name());
                if m.rules.get(*rule as usize).is_some_and(|r| r.parallel > 1)
                    && matches!(action, RuleAction::Activated | RuleAction::Ended)
                {
                    let _ = write!(o, ",\"activation\":{slot}");
                }
            }
            Body::Op {
                op,
                behaviour,
                rule,
                applied,
                adopted,
                full,
                args,
            } => {
                field(&mut o, "op", op);
                // A refused join names the behaviour, not an instance.
                let who = match m.behaviours.get(*behaviour as usize) {
                    Some(d) if *full => alloc::borrow::Cow::Borrowed(d.name.as_str()),
                    _ => beh(*behaviour),
                };
                field(&mut o, "behaviour", &who);
                let _ = write!(o, ",\"rule\":{rule},\"applied\":{applied}");
                if *adopted {
                    o.push_str(",\"adopted\":true");
                }
                if *full {
                    o.push_str(",\"full\":true");
                }
                if !args.is_empty() {
                    o.push_str(",\"args\":");
                    let params = m
                        .slot_def(*behaviour)
                        .map(|b| b.params.iter().map(|p| p.1).collect::<Vec<_>>())
                        .unwrap_or_default();
                    write_values(&mut o, args, &params, &m.types);
                    // An adopted behaviour keeps the arguments it runs with:
                    // these were not taken (`restart` runs it anew).
                    if *adopted {
                        o.push_str(",\"args_ignored\":true");
                    }
                }
            }
            Body::State {
                behaviour,
                from,
                to,
                reason,
            } => {
                field(&mut o, "behaviour", &beh(*behaviour));
                field(&mut o, "from", from.name());
                field(&mut o, "to", to.name());
                field(&mut o, "reason", &reason_text(m, reason));
                if let Reason::Resource { holder, .. } = reason {
                    field(&mut o, "held_by", &beh(*holder));
                }
            }
            Body::Call {
                behaviour,
                ext,
                args,
                ticket,
                hook,
                handler,
            } => {
                let b = (*behaviour != u32::MAX).then_some(*behaviour);
                write_who(&mut o, b.map(beh).as_deref(), *handler);
                let x = m.externs.get(*ext as usize);
                field(&mut o, "fn", x.map_or("?", |x| x.name.as_str()));
                o.push_str(",\"args\":");
                write_values(&mut o, args, x.map_or(&[][..], |x| &x.params), &m.types);
                if let Some(t) = ticket {
                    let _ = write!(o, ",\"ticket\":{t}");
                }
                if *hook {
                    o.push_str(",\"hook\":true");
                }
            }
            Body::Log {
                behaviour,
                handler,
                hook,
                text,
            } => {
                write_who(&mut o, behaviour.map(beh).as_deref(), *handler);
                field(&mut o, "fn", "log");
                o.push_str(",\"args\":[");
                write_str(&mut o, text);
                o.push(']');
                if *hook {
                    o.push_str(",\"hook\":true");
                }
            }
            Body::Fault {
                who,
                message,
                dropped,
            } => {
                field(&mut o, "behaviour", who);
                field(&mut o, "message", message);
                if *dropped {
                    o.push_str(",\"raised\":false");
                }
            }
            Body::Hook { behaviour, hook } => {
                field(&mut o, "behaviour", &beh(*behaviour));
                field(&mut o, "hook", hook.name());
            }
            Body::Emit {
                event,
                args,
                behaviour,
                handler,
                hook,
            } => {
                event_and_args(&mut o, m, *event, args);
                write_who(&mut o, behaviour.map(beh).as_deref(), *handler);
                if *hook {
                    o.push_str(",\"hook\":true");
                }
            }
            Body::Ticket {
                behaviour,
                ticket,
                action,
            } => {
                field(&mut o, "behaviour", &beh(*behaviour));
                let _ = write!(o, ",\"ticket\":{ticket}");
                field(&mut o, "action", action.name());
            }
            Body::Budget {
                behaviour,
                what,
                ticks,
            } => {
                field(&mut o, "behaviour", &beh(*behaviour));
                field(&mut o, "what", what.name());
                let _ = write!(o, ",\"ticks\":{ticks}");
            }
            Body::TickStats {
                instructions,
                bounded_instructions,
                budget_left,
                threads_run,
                skipped,
            } => {
                let _ = write!(
                    o,
                    ",\"instructions\":{instructions},\"bounded_instructions\":{bounded_instructions},\"budget_left\":{budget_left},\"threads_run\":{threads_run},\"skipped\":{skipped}"
                );
            }
        }
        o.push('}');
        o
    }
}

/// The reason as the trace writes it: `join`, `resource legs`,
/// `preempted by HelpVoice`, …
pub fn reason_text(m: &Module, r: &Reason) -> String {
    let rule_event = |rule: u32| {
        m.rules
            .get(rule as usize)
            .and_then(|r| r.handlers.first())
            .and_then(|h| m.events.get(h.event as usize))
            .map_or("?".to_owned(), |e| e.name.clone())
    };
    match r {
        Reason::Join { rule } => format!("join by {}", rule_event(*rule)),
        Reason::Suspend { rule } => format!("suspend by {}", rule_event(*rule)),
        Reason::Resume { rule } => format!("resume by {}", rule_event(*rule)),
        Reason::Quit { rule } => format!("quit by {}", rule_event(*rule)),
        Reason::Resource { resource, .. } => format!(
            "resource {}",
            m.resources
                .get(*resource as usize)
                .map_or("?", |s| s.as_str())
        ),
        Reason::ResourceBack => "resources back".to_owned(),
        Reason::PreemptedBy { rule } => format!("preempted by {}", rule_event(*rule)),
        Reason::PreemptionEnded => "preemption ended".to_owned(),
        Reason::Wait => "wait".to_owned(),
        Reason::WaitUntil => "wait until".to_owned(),
        Reason::Async => "async call".to_owned(),
        Reason::Woke => "woke".to_owned(),
        Reason::Completed => "async call completed".to_owned(),
        Reason::TimedOut => "async call timed out".to_owned(),
        Reason::Finished => "finished".to_owned(),
        Reason::Fault => "fault".to_owned(),
    }
}

fn field(o: &mut String, name: &str, value: &str) {
    let _ = write!(o, ",\"{name}\":");
    write_str(o, value);
}

/// Who made a call, a log line or an emit: `"behaviour":…`, else a rule's
/// handler as `"rule":R,"handler":H`, else `"behaviour":null`.
fn write_who(o: &mut String, behaviour: Option<&str>, handler: Option<(u32, u32)>) {
    match (behaviour, handler) {
        (Some(b), _) => field(o, "behaviour", b),
        (None, Some((r, h))) => {
            let _ = write!(o, ",\"rule\":{r},\"handler\":{h}");
        }
        (None, None) => o.push_str(",\"behaviour\":null"),
    }
}

/// Writes `us` as the trace's `t_ms`: whole milliseconds, or with three
/// decimals (`decimals`, or when it is not a whole millisecond).
pub fn write_ms(o: &mut String, us: i64, decimals: bool) {
    if !decimals && us % 1000 == 0 {
        let _ = write!(o, "{}", us / 1000);
    } else {
        let _ = write!(o, "{}.{:03}", us / 1000, (us % 1000).abs());
    }
}

/// JSON string with escapes.
pub fn write_str(o: &mut String, s: &str) {
    o.push('"');
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\r' => o.push_str("\\r"),
            '\t' => o.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(o, "\\u{:04x}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
}

/// `"event":NAME,"args":[…]`, the values written as the event's types.
fn event_and_args(o: &mut String, m: &Module, event: u32, args: &[Value]) {
    let name = m
        .events
        .get(event as usize)
        .map_or("?", |x| x.name.as_str());
    field(o, "event", name);
    o.push_str(",\"args\":");
    let types = m.event_types(rpl_bytecode::ids::EventId(event));
    write_values(o, args, &types, &m.types);
}

/// Values by their static types: ints and floats as numbers, bools as
/// booleans, strings as strings, durations as text (`"1.5s"`), and
/// non-finite floats as the strings `"NaN"`, `"inf"`, `"-inf"`; records as
/// objects by field name, lists as arrays, enums as their variant's name.
pub fn write_values(o: &mut String, vs: &[Value], types: &[Type], defs: &[TypeDef]) {
    o.push('[');
    for (i, v) in vs.iter().enumerate() {
        if i > 0 {
            o.push(',');
        }
        write_value(o, v, types.get(i).copied().unwrap_or(Type::Int), defs);
    }
    o.push(']');
}

/// One value as JSON, by its static type (see [`write_values`]).
pub fn write_value(o: &mut String, v: &Value, ty: Type, defs: &[TypeDef]) {
    let def = ty.def().and_then(|i| defs.get(i as usize));
    match (v, ty) {
        (Value::Int(i), Type::Enum(_)) => match def {
            Some(TypeDef::Enum { variants, .. }) if (*i as u64) < variants.len() as u64 => {
                write_str(o, &variants[*i as usize])
            }
            _ => {
                let _ = write!(o, "{i}");
            }
        },
        (Value::Agg(a), Type::Record(_)) => {
            o.push('{');
            if let Some(TypeDef::Record { fields, .. }) = def {
                for (k, (v, (name, t))) in a.items().iter().zip(fields).enumerate() {
                    if k > 0 {
                        o.push(',');
                    }
                    write_str(o, name);
                    o.push(':');
                    write_value(o, v, *t, defs);
                }
            }
            o.push('}');
        }
        // A list, or a map as its pairs in key order (JSON objects key by
        // strings only): `[{"key":1,"value":"a"}]`.
        (Value::Agg(a), _) => {
            let elem = def.and_then(TypeDef::items).map_or(Type::Int, |(e, _)| e);
            o.push('[');
            for (k, v) in a.items().iter().enumerate() {
                if k > 0 {
                    o.push(',');
                }
                write_value(o, v, elem, defs);
            }
            o.push(']');
        }
        (Value::Int(i), Type::Bool) => o.push_str(if *i != 0 { "true" } else { "false" }),
        (Value::Int(_), Type::Duration) => write_str(o, &v.display(Type::Duration).to_string()),
        (Value::Int(i), _) => {
            let _ = write!(o, "{i}");
        }
        (Value::Float(x), _) if x.is_finite() => {
            let _ = write!(o, "{}", v.display(Type::Float));
            let _ = x;
        }
        (Value::Float(x), _) => write_str(o, &format!("{x}")),
        (Value::Str(s), _) => write_str(o, s.as_str()),
    }
}
