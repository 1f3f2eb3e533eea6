//! The readable trace: what `rpl run` (and `--live`) print on stdout, one
//! line per record, with names from the module and the clock of the run;
//! and the summary's accounting.

use super::Color;
use rpl::trace::{Body, Record, RuleAction, State};
use rpl_bytecode::Module;
use std::io::IsTerminal;

pub struct Style {
    on: bool,
}

impl Style {
    /// Colour on stdout as `--color` asks (`auto`: a terminal, no `NO_COLOR`).
    pub fn for_output(color: Color) -> Style {
        Style {
            on: match color {
                Color::Always => true,
                Color::Never => false,
                Color::Auto => {
                    std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none()
                }
            },
        }
    }

    fn paint(&self, code: &str, text: &str) -> String {
        if self.on {
            format!("\x1b[{code}m{text}\x1b[0m")
        } else {
            text.to_owned()
        }
    }
}

/// `09:59:10.000`: the virtual clock; `+1d 06:00:00.000` past the first
/// midnight of the run; with microseconds (`00:00:00.004500`) when the
/// period is not a whole number of milliseconds.
pub fn clock_at(start_us: i64, t_us: i64, micros: bool) -> String {
    const DAY: i64 = 86_400_000_000;
    let total = start_us + t_us;
    let (day, c) = (total.div_euclid(DAY), total.rem_euclid(DAY));
    let s = c / 1_000_000;
    let mut out = if day > 0 {
        format!("+{day}d ")
    } else {
        String::new()
    };
    out += &format!("{:02}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60);
    if micros {
        out += &format!(".{:06}", c % 1_000_000);
    } else {
        out += &format!(".{:03}", c / 1000 % 1000);
    }
    out
}

/// [`clock_at`] in milliseconds.
pub fn clock(start_us: i64, t_us: i64) -> String {
    clock_at(start_us, t_us, false)
}

/// Who made a call, a log line or an emit: `$Behaviour`, or a rule's
/// handler as `#R @Top/@Nested`.
fn who(m: &Module, behaviour: Option<u32>, handler: Option<(u32, u32)>) -> Option<String> {
    match (behaviour, handler) {
        (Some(b), _) => m.slot_def(b).map(|_| format!("${}", m.slot_name(b))),
        (None, Some((r, h))) => Some(format!("#{r} {}", handler_path(m, r, h))),
        (None, None) => None,
    }
}

/// `@EveryHour/@TrashChecked`: a handler by the path of events from its
/// rule's top handler.
fn handler_path(m: &Module, rule: u32, handler: u32) -> String {
    let Some(r) = m.rules.get(rule as usize) else {
        return "?".to_owned();
    };
    let mut path = Vec::new();
    let mut h = Some(handler);
    while let Some(i) = h {
        let Some(d) = r.handlers.get(i as usize) else {
            break;
        };
        path.push(
            m.events
                .get(d.event as usize)
                .map_or("@?".to_owned(), |e| format!("@{}", e.name)),
        );
        h = d.parent;
        if path.len() > r.handlers.len() {
            break;
        }
    }
    path.reverse();
    path.join("/")
}

/// One readable line for a record, or `None` for records the readable
/// trace leaves out.
/// Values as the readable trace shows them: scalars as the JSONL writes
/// them, records, lists and enums as source writes them (`Point { x: 1.0,
/// y: 2.0 }`, `Mode::Busy`).
fn show_values(values: &[rpl::Value], types: &[rpl::Type], m: &Module) -> String {
    let mut out = String::new();
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        let t = types.get(i).copied().unwrap_or(rpl::Type::Int);
        if t.def().is_some() {
            out.push_str(&v.display_in(t, &m.types).to_string());
        } else {
            rpl::trace::write_value(&mut out, v, t, &m.types);
        }
    }
    out
}

pub fn readable(r: &Record, m: &Module, style: &Style, start_us: i64) -> Option<String> {
    let beh = |b: u32| format!("${}", m.slot_name(b));
    let ev = |e: u32| {
        m.events
            .get(e as usize)
            .map_or("?".to_owned(), |x| format!("@{}", x.name))
    };
    let text = match &r.body {
        Body::Event {
            event,
            source,
            args: values,
            count,
        } => {
            let args = show_values(values, &m.event_types(rpl::EventId(*event)), m);
            let args = if args.is_empty() {
                String::new()
            } else {
                format!("({args})")
            };
            let count = if *count > 1 {
                format!(" ×{count}")
            } else {
                String::new()
            };
            style.paint("1;36", &format!("{}{args}{count}", ev(*event)))
                + &style.paint("2", &format!("  {}", source.name()))
        }
        Body::Rule {
            rule,
            handler,
            event,
            action,
            slot,
            args,
        } => {
            let shown = if action.is_held() {
                let types = m.event_types(rpl::EventId(*event));
                format!("{}({})", ev(*event), show_values(args, &types, m))
            } else {
                ev(*event)
            };
            let mut what = if *handler == 0 {
                format!("rule #{rule} {shown}")
            } else {
                format!("rule #{rule} {}", handler_path(m, *rule, *handler))
            };
            if m.rules.get(*rule as usize).is_some_and(|r| r.parallel > 1)
                && matches!(action, RuleAction::Activated | RuleAction::Ended)
            {
                what.push_str(&format!(" (activation {slot})"));
            }
            style.paint(
                "35",
                &format!("{what}: {}", action.name().replace('_', " ")),
            )
        }
        Body::Op {
            op,
            behaviour,
            applied,
            adopted,
            full,
            args,
            ..
        } => {
            let note = match (applied, adopted, full) {
                (_, _, true) => " (refused: every instance is live)",
                (false, _, _) => " (no effect)",
                (true, true, _) => " (adopted: it now belongs to both rules)",
                (true, false, _) => "",
            };
            let args = if args.is_empty() {
                String::new()
            } else {
                let types: Vec<rpl::Type> = m
                    .slot_def(*behaviour)
                    .map_or(Vec::new(), |b| b.params.iter().map(|p| p.1).collect());
                format!("({})", show_values(args, &types, m))
            };
            style.paint("33", &format!("{op} {}{args}{note}", beh(*behaviour)))
        }
        Body::State {
            behaviour,
            from,
            to,
            reason,
        } => {
            let colour = match to {
                State::Running => "32",
                State::Waiting => "2",
                State::Suspended | State::Preempted => "33",
                State::Faulted => "31",
                _ => "34",
            };
            format!(
                "{} {} -> {}  {}",
                beh(*behaviour),
                from.name(),
                style.paint(colour, to.name()),
                style.paint(
                    "2",
                    &format!(
                        "({}{})",
                        rpl::trace::reason_text(m, reason),
                        match reason {
                            rpl::trace::Reason::Resource { holder, .. } =>
                                format!(" held by {}", beh(*holder)),
                            _ => String::new(),
                        }
                    )
                )
            )
        }
        Body::Call {
            behaviour,
            ext,
            args: values,
            ticket,
            hook,
            handler,
        } => {
            let x = m.externs.get(*ext as usize);
            let args = show_values(values, x.map_or(&[][..], |x| &x.params), m);
            let ticket = if ticket.is_some() { " …" } else { "" };
            let hook = if *hook { "  (in a hook)" } else { "" };
            style.paint(
                "2",
                &format!(
                    "{} {}({args}){ticket}{hook}",
                    who(m, (*behaviour != u32::MAX).then_some(*behaviour), *handler)
                        .unwrap_or_else(|| "?".to_owned()),
                    x.map_or("?", |x| x.name.as_str()),
                ),
            )
        }
        // The program's own text: control characters are shown escaped,
        // so that a program cannot drive the terminal.
        Body::Log {
            behaviour,
            handler,
            hook,
            text,
        } => {
            let hook = if *hook { "  (in a hook)" } else { "" };
            match who(m, *behaviour, *handler) {
                Some(w) => format!("{w} log: {}{hook}", escape_controls(text)),
                None => format!("log: {}", escape_controls(text)),
            }
        }
        Body::Fault {
            who,
            message,
            dropped,
        } => {
            let note = if *dropped {
                " (no @Fault raised: the tick's event queue is full)"
            } else {
                ""
            };
            style.paint("1;31", &format!("FAULT in {who}: {message}{note}"))
        }
        Body::Hook { behaviour, hook } => {
            style.paint("2", &format!("{} on {}", beh(*behaviour), hook.name()))
        }
        Body::Emit {
            event,
            args,
            behaviour,
            handler,
            hook,
        } => {
            let args = show_values(args, &m.event_types(rpl::EventId(*event)), m);
            let args = if args.is_empty() {
                String::new()
            } else {
                format!("({args})")
            };
            let who = who(m, *behaviour, *handler).unwrap_or_else(|| "?".to_owned());
            let hook = if *hook { "  (in a hook)" } else { "" };
            style.paint("36", &format!("{who} emit {}{args}{hook}", ev(*event)))
        }
        Body::Ticket {
            behaviour,
            ticket,
            action,
        } => style.paint(
            "33",
            &format!("{} async call {ticket} {}", beh(*behaviour), action.name()),
        ),
        Body::Budget {
            behaviour,
            what,
            ticks,
        } => {
            let what = match what {
                rpl_vm::sched::trace::BudgetWhat::Skipped => {
                    format!("skipped by the tick budget ({ticks} ticks in a row)")
                }
                rpl_vm::sched::trace::BudgetWhat::SliceSpent => {
                    format!("spent its whole slice {ticks} ticks in a row")
                }
            };
            style.paint("1;33", &format!("{} {what}", beh(*behaviour)))
        }
        Body::TickStats { .. } => return None,
    };
    Some(format!(
        "{}  {text}",
        style.paint("2", &clock_at(start_us, r.t_us, r.ms_decimals))
    ))
}

/// `text` with control characters (escape sequences, carriage returns,
/// …) written as `\u{1b}`, the rest as is.
fn escape_controls(text: &str) -> String {
    let mut o = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            o.extend(c.escape_unicode());
        } else {
            o.push(c);
        }
    }
    o
}

/// The summary's account of what was ignored, starved or ran long, one
/// line per kind (none when nothing was).
pub fn accounting(m: &Module, c: &rpl_vm::Counters) -> Vec<String> {
    let rule = |r: usize| {
        let e = m.rules[r].handlers[0].event as usize;
        format!("#{r} @{}", m.events[e].name)
    };
    let list = |v: &[u64], name: &dyn Fn(usize) -> String, unit: &str| -> Vec<String> {
        v.iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(i, &n)| format!("{} ({n} {unit})", name(i)))
            .collect()
    };
    let beh = |b: usize| format!("${}", m.slot_name(b as u32));
    let def = |b: usize| format!("${}", m.behaviours[b].name);
    let mut out = Vec::new();
    let ignored = list(&c.ignored, &rule, "ignored");
    if !ignored.is_empty() {
        out.push(format!(
            "occurrences ignored while the rule was live: {}",
            ignored.join(", ")
        ));
    }
    let overran = list(&c.overran, &rule, "times");
    if !overran.is_empty() {
        out.push(format!(
            "periodic rules whose activation outlived their period: {}",
            overran.join(", ")
        ));
    }
    let queued = list(&c.queued, &rule, "held");
    if !queued.is_empty() {
        out.push(format!(
            "occurrences held while the rule was live: {}",
            queued.join(", ")
        ));
    }
    let refused = list(&c.refused, &def, "refused");
    if !refused.is_empty() {
        out.push(format!(
            "joins refused with every instance live: {}",
            refused.join(", ")
        ));
    }
    let skipped = list(&c.skipped, &beh, "ticks");
    if !skipped.is_empty() {
        out.push(format!(
            "behaviours the tick budget skipped: {}",
            skipped.join(", ")
        ));
    }
    let long: Vec<u64> = c
        .longest_slice_streak
        .iter()
        .map(|&n| if n >= rpl_vm::LONG_SLICE_STREAK { n } else { 0 })
        .collect();
    let long = list(&long, &beh, "consecutive ticks");
    if !long.is_empty() {
        out.push(format!(
            "behaviours that spent their whole slice tick after tick: {}",
            long.join(", ")
        ));
    }
    out
}
