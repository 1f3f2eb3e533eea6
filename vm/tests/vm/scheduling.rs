//! Scheduling properties over generated programs and inputs (the
//! scheduler issue's list), and the runaway-behaviour test.

use proptest::prelude::*;
use rpl_bytecode::{Type, Value};
use rpl_vm::{verify, Config, Linker, State, TickInputs, Vm};
use serde_json::Value as Json;
use std::collections::BTreeMap;

#[derive(Debug, Clone)]
enum Step {
    Mark,
    Wait(u8),
    Emit(u8),
    Spin(u8),
    Until,
}

#[derive(Debug, Clone)]
struct Beh {
    uses: Vec<u8>,
    body: Vec<Step>,
    looping: bool,
}

#[derive(Debug, Clone)]
enum OpG {
    Join(u8),
    Suspend(u8),
    Resume(u8),
    Quit(u8),
    Restart(u8),
    /// `emit E(n)` from a handler: handlers that emit their own event
    /// amplify, which the per-tick queue limit must cap.
    Emit(u8),
}

#[derive(Debug, Clone)]
struct RuleG {
    above: Vec<(u8, bool)>,
    ops: Vec<OpG>,
    nested: Vec<(u8, Vec<OpG>)>,
}

#[derive(Debug, Clone)]
struct Gen {
    resources: u8,
    behs: Vec<Beh>,
    rules: Vec<RuleG>,
    /// (tick, event) injections and (tick, flag) sensor toggles.
    inject: Vec<(u8, u8)>,
    toggles: Vec<(u8, bool)>,
    budget: u64,
    slice: u64,
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        Just(Step::Mark),
        (1u8..40).prop_map(Step::Wait),
        (0u8..6).prop_map(Step::Emit),
        (1u8..200).prop_map(Step::Spin),
        Just(Step::Until),
    ]
}

fn op(nb: u8) -> impl Strategy<Value = OpG> {
    prop_oneof![
        (0..nb).prop_map(OpG::Join),
        (0..nb).prop_map(OpG::Suspend),
        (0..nb).prop_map(OpG::Resume),
        (0..nb).prop_map(OpG::Quit),
        (0..nb).prop_map(OpG::Restart),
        (0u8..6).prop_map(OpG::Emit),
    ]
}

fn gen() -> impl Strategy<Value = Gen> {
    (1u8..4, 1u8..6).prop_flat_map(|(nr, nb)| {
        let beh = (
            prop::collection::vec(0..nr, 0..3),
            prop::collection::vec(step(), 1..5),
            any::<bool>(),
        )
            .prop_map(|(uses, body, looping)| Beh {
                uses,
                body,
                looping,
            });
        let rule = (
            prop::collection::vec((0u8..6, any::<bool>()), 0..3),
            prop::collection::vec(op(nb), 1..4),
            prop::collection::vec((0u8..6, prop::collection::vec(op(nb), 1..3)), 0..3),
        )
            .prop_map(|(above, ops, nested)| RuleG { above, ops, nested });
        (
            Just(nr),
            prop::collection::vec(beh, nb as usize),
            prop::collection::vec(rule, 1..6),
            prop::collection::vec((0u8..60, 0u8..6), 0..14),
            prop::collection::vec((0u8..60, any::<bool>()), 0..6),
            prop_oneof![Just(50u64), Just(400), Just(100_000)],
            prop_oneof![Just(20u64), Just(150), Just(10_000)],
        )
            .prop_map(
                |(resources, behs, rules, inject, toggles, budget, slice)| Gen {
                    resources,
                    behs,
                    rules,
                    inject,
                    toggles,
                    budget,
                    slice,
                },
            )
    })
}

/// The program: rule i handles event Ei and may rank above earlier rules'
/// events only, so the priorities never form a cycle.
fn source(g: &Gen) -> String {
    let nr = g.rules.len();
    let mut s = String::from("extern fn mark(b: int, n: int);\nsensor flag: bool;\nvar seq: int = 0;\nvar sink: int = 0;\n");
    let res: Vec<String> = (0..g.resources).map(|r| format!("r{r}")).collect();
    s += &format!("resource {};\n", res.join(", "));
    for e in 0..6 {
        s += &format!("@E{e} (n: int);\n");
    }
    s += "@Flag [flag] { when flag { fire(); } }\n";
    for (i, b) in g.behs.iter().enumerate() {
        let mut uses: Vec<u8> = b.uses.clone();
        uses.sort_unstable();
        uses.dedup();
        let uses = if uses.is_empty() {
            String::new()
        } else {
            format!(
                "uses {}",
                uses.iter()
                    .map(|r| format!("r{r}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let mut body = String::new();
        for st in &b.body {
            body += &match st {
                Step::Mark => format!("seq += 1; mark({i}, seq); "),
                Step::Wait(ms) => format!("wait {ms}ms; "),
                Step::Emit(e) => format!("seq += 1; mark({i}, -seq); emit E{}(seq); ", e % 6),
                Step::Spin(n) => format!("for k in 0..{n} {{ sink += k; }} "),
                Step::Until => "wait until flag; ".to_owned(),
            };
        }
        if b.looping {
            body = format!("loop {{ {body} wait 10ms; }}");
        }
        s += &format!(
            "$B{i} {uses} {{ {body} }} on suspend {{ mark({i}, 1000000); }} on resume {{ mark({i}, 2000000); }} on quit {{ mark({i}, 3000000); }}\n"
        );
    }
    let ops = |ops: &[OpG]| -> String {
        ops.iter()
            .map(|o| match o {
                OpG::Join(b) => format!("join $B{b}; "),
                OpG::Suspend(b) => format!("suspend $B{b}; "),
                OpG::Resume(b) => format!("resume $B{b}; "),
                OpG::Quit(b) => format!("quit $B{b}; "),
                OpG::Restart(b) => format!("restart $B{b}; "),
                OpG::Emit(e) => format!("emit E{e}(0); "),
            })
            .collect()
    };
    for (i, r) in g.rules.iter().enumerate() {
        let rel: Vec<String> = r
            .above
            .iter()
            .filter(|(e, _)| (*e as usize) < i && (*e as usize) < nr)
            .map(|(e, pre)| format!("{}(E{e})", if *pre { ">>" } else { ">" }))
            .collect();
        let rel = if rel.is_empty() {
            String::new()
        } else {
            format!("({})", rel.join(" "))
        };
        let nested: String = r
            .nested
            .iter()
            .map(|(e, o)| format!("@E{} {{ {} }} ", e % 6, ops(o)))
            .collect();
        s += &format!("#{rel} @E{i} {{ {}{nested}}}\n", ops(&r.ops));
    }
    s
}

/// A small queue limit, so that amplifying handlers reach it in a few ticks.
const QUEUE_LIMIT: usize = 32;

struct Run {
    jsonl: Vec<String>,
    violations: Vec<String>,
}

fn run(g: &Gen) -> Run {
    let src = source(g);
    let module = rpl_compiler::compile(&src, "gen.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    let program = verify(module).unwrap_or_else(|e| panic!("{src}\n{e}"));
    let m = program.module().clone();
    let mut l = Linker::new();
    l.func("mark", &[Type::Int, Type::Int], Type::Unit, |_| {
        Ok(Value::Int(0))
    });
    let mut config = Config {
        budget: g.budget,
        slice: g.slice,
        ..Config::default()
    };
    config.limits.queued_events = QUEUE_LIMIT;
    let mut vm = Vm::new(program, l, config).expect("links");
    let mut out = Run {
        jsonl: Vec::new(),
        violations: Vec::new(),
    };
    let mut shown: BTreeMap<String, String> = BTreeMap::new();
    let mut hooks = Hooks::default();
    // Rules with a handler on each event, from the module itself.
    let mut handling: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for (ri, r) in m.rules.iter().enumerate() {
        for h in &r.handlers {
            let e = m.events[h.event as usize].name.clone();
            let list = handling.entry(e).or_default();
            if !list.contains(&(ri as u64)) {
                list.push(ri as u64);
            }
        }
    }
    let mut marks: BTreeMap<i64, u64> = BTreeMap::new();
    let mut set_flag_at = None;
    for tick in 0..80u64 {
        let mut inputs = TickInputs::default();
        for &(t, e) in &g.inject {
            if t as u64 == tick {
                inputs.events.push((
                    m.event(&format!("E{e}")).expect("event"),
                    vec![Value::Int(0)],
                ));
            }
        }
        for &(t, v) in &g.toggles {
            if t as u64 == tick {
                inputs
                    .sensors
                    .push((rpl_vm::SensorId(0), Value::Int(v as i64)));
                if v {
                    set_flag_at = Some(tick);
                }
            }
        }
        let report = vm.tick(&inputs).expect("inputs fit");
        let stats = report.stats;
        let records: Vec<Json> = report
            .records
            .iter()
            .map(|r| {
                let line = r.to_json(&m);
                out.jsonl.push(line.clone());
                serde_json::from_str(&line).expect("json")
            })
            .collect();
        let occurrences = records
            .iter()
            .filter(|r| text(r, "kind") == "event")
            .count();
        // Emitted occurrences are capped per tick; the rest come from the
        // host (at most 14), timers and detectors (a handful).
        if occurrences > QUEUE_LIMIT + 64 {
            out.violations.push(format!(
                "tick {tick}: {occurrences} occurrences, past the queue limit of {QUEUE_LIMIT}"
            ));
        }
        if stats.instructions > g.budget {
            out.violations.push(format!(
                "tick {tick}: {} instructions over a budget of {}",
                stats.instructions, g.budget
            ));
        }
        if stats.skipped > 0 && stats.budget_left > 0 {
            out.violations.push(format!(
                "tick {tick}: {} runnable behaviours skipped with budget left",
                stats.skipped
            ));
        }
        nothing_lost(tick, &records, &handling, &mut out.violations);
        for r in &records {
            hooks.see(tick, r, &mut out.violations);
        }
        hooks.agree(tick, &shown_after(&shown, &records), &mut out.violations);
        for r in &records {
            match text(r, "kind") {
                "state" => {
                    shown.insert(text(r, "behaviour").to_owned(), text(r, "to").to_owned());
                }
                "call" if r.get("hook").is_none() => {
                    let b = text(r, "behaviour").to_owned();
                    let st = shown.get(&b).cloned().unwrap_or_default();
                    if st != "running" {
                        out.violations
                            .push(format!("tick {tick}: {b} executed while {st}: {r}"));
                    }
                    if text(r, "fn") == "mark" {
                        let n = args(r)[1].as_i64().expect("mark's second argument");
                        if n < 0 {
                            marks.insert(-n, tick);
                        }
                    }
                }
                "event" if text(r, "source") == "emit" => {
                    let n = args(r)[0].as_i64().expect("E's argument");
                    if let Some(&at) = marks.get(&n) {
                        // The emit follows its mark in the same slice
                        // unless a small slice or budget split them.
                        let exact = g.slice >= 10_000 && g.budget >= 100_000;
                        if (exact && at + 1 != tick) || tick <= at {
                            out.violations.push(format!(
                                "event {n} emitted in tick {at} dispatched in tick {tick}"
                            ));
                        }
                    }
                    // No mark for n: with a small slice another behaviour
                    // can bump `seq` between a mark and its emit.
                }
                "event" if text(r, "source") == "detector" && set_flag_at != Some(tick) => {
                    out.violations.push(format!(
                        "tick {tick}: @Flag detected without its input changing this tick"
                    ));
                }
                _ => {}
            }
        }
        // Resources: no holder below a higher-level behaviour waiting for
        // it, unless that behaviour also waits for a resource held at its
        // own level or above (all or nothing: then it takes none).
        for (ri, _) in m.resources.iter().enumerate() {
            let Some(h) = vm.holder(rpl_vm::ResourceId(ri as u32)) else {
                continue;
            };
            for (bi, bd) in m.behaviours.iter().enumerate() {
                let b = rpl_vm::BehId(bi as u32);
                let blocked_at_its_level = bd.uses.iter().any(|&u| {
                    vm.holder(rpl_vm::ResourceId(u))
                        .is_some_and(|o| o != b && vm.level(o) >= vm.level(b))
                });
                if vm.state(b) == State::Preempted
                    && bd.uses.contains(&(ri as u32))
                    && vm.level(b) > vm.level(h)
                    && !blocked_at_its_level
                    && !preempted_by_rule(&vm, &m, b)
                {
                    out.violations.push(format!(
                        "tick {tick}: $B{} holds r{ri} while higher $B{} waits for it",
                        h.0, b.0
                    ));
                }
            }
        }
        // >>: while every rule owning a behaviour is preempted by a live
        // rule that does not own it, it does not run.
        for b in rpl_vm::BehId::rows(m.behaviours.len()) {
            if preempted_by_rule(&vm, &m, b)
                && matches!(vm.state(b), State::Running | State::Waiting)
            {
                out.violations.push(format!(
                    "tick {tick}: $B{} is {:?} while live >> rules preempt all its owners {:?}",
                    b.0,
                    vm.state(b),
                    vm.owners(b)
                ));
            }
        }
    }
    out
}

/// "Nothing lost": every (occurrence, rule that handles its event) pair of
/// a tick ends in exactly one rule record saying what became of it. (The
/// generated handlers have no guards, so each offer ends in `activated`,
/// `entered`, `ignored_live`, `not_armed`, or `faulted` when an emit found
/// the tick's queue full.)
fn nothing_lost(
    tick: u64,
    records: &[Json],
    handling: &BTreeMap<String, Vec<u64>>,
    violations: &mut Vec<String>,
) {
    let mut offered: BTreeMap<(u64, String), i64> = BTreeMap::new();
    for r in records {
        match text(r, "kind") {
            "event" => {
                for &rule in handling.get(text(r, "event")).into_iter().flatten() {
                    *offered
                        .entry((rule, text(r, "event").to_owned()))
                        .or_default() += 1;
                }
            }
            "rule" => {
                let action = text(r, "action");
                if matches!(
                    action,
                    "activated" | "entered" | "ignored_live" | "not_armed" | "faulted"
                ) {
                    let rule = r["rule"].as_u64().expect("rule index");
                    *offered
                        .entry((rule, text(r, "event").to_owned()))
                        .or_default() -= 1;
                } else if action != "ended" {
                    violations.push(format!("tick {tick}: unexpected rule action: {r}"));
                }
            }
            _ => {}
        }
    }
    for ((rule, event), n) in offered {
        if n != 0 {
            violations.push(format!(
                "tick {tick}: {} occurrence(s) of @{event} offered to rule {rule} {}",
                n.abs(),
                if n > 0 {
                    "without a record of what became of them"
                } else {
                    "recorded but never offered"
                }
            ));
        }
    }
}

/// "Balanced hooks": per behaviour and life, `on suspend` and `on resume`
/// alternate, starting with `on suspend`; `on quit` runs at most once; and
/// at the end of every tick a behaviour is between an `on suspend` and its
/// `on resume` exactly when it is suspended or preempted.
#[derive(Default)]
struct Hooks {
    /// Per behaviour: held (an `on suspend` without its `on resume`), and
    /// whether `on quit` ran in this life.
    state: BTreeMap<String, (bool, bool)>,
}

impl Hooks {
    fn see(&mut self, tick: u64, r: &Json, violations: &mut Vec<String>) {
        match text(r, "kind") {
            "state" => {
                let live = |s: &str| matches!(s, "running" | "waiting" | "suspended" | "preempted");
                if !live(text(r, "from")) && live(text(r, "to")) {
                    self.state
                        .insert(text(r, "behaviour").to_owned(), (false, false));
                }
            }
            "hook" => {
                let b = text(r, "behaviour").to_owned();
                let (held, quit) = self.state.entry(b.clone()).or_default();
                match text(r, "hook") {
                    "suspend" if *held => violations.push(format!(
                        "tick {tick}: ${b}: on suspend twice without on resume"
                    )),
                    "resume" if !*held => {
                        violations.push(format!("tick {tick}: ${b}: on resume without on suspend"))
                    }
                    "quit" if *quit => {
                        violations.push(format!("tick {tick}: ${b}: on quit twice in one life"))
                    }
                    "suspend" => *held = true,
                    "resume" => *held = false,
                    _ => *quit = true,
                }
            }
            _ => {}
        }
    }

    fn agree(&self, tick: u64, shown: &BTreeMap<String, String>, violations: &mut Vec<String>) {
        for (b, (held, _)) in &self.state {
            let st = shown.get(b).map_or("inactive", String::as_str);
            let paused = matches!(st, "suspended" | "preempted");
            let live = paused || matches!(st, "running" | "waiting");
            if live && paused != *held {
                violations.push(format!(
                    "tick {tick}: ${b} is {st} but its hooks say it is {}",
                    if *held { "held" } else { "active" }
                ));
            }
        }
    }
}

/// The states shown after a tick's records.
fn shown_after(before: &BTreeMap<String, String>, records: &[Json]) -> BTreeMap<String, String> {
    let mut s = before.clone();
    for r in records {
        if text(r, "kind") == "state" {
            s.insert(text(r, "behaviour").to_owned(), text(r, "to").to_owned());
        }
    }
    s
}

/// A string field of a trace record; a field that is missing or not a
/// string fails the test, so a renamed field cannot weaken a check.
fn text<'a>(r: &'a Json, key: &str) -> &'a str {
    r.get(key)
        .and_then(Json::as_str)
        .unwrap_or_else(|| panic!("record without a string `{key}`: {r}"))
}

/// The arguments of a record, which must have them.
fn args(r: &Json) -> &[Json] {
    r.get("args")
        .and_then(Json::as_array)
        .unwrap_or_else(|| panic!("record without `args`: {r}"))
}

/// Whether live `>>` rules freeze `b`: every rule owning it is preempted by
/// a live rule that does not own it itself (semantics §2.6).
fn preempted_by_rule(vm: &Vm, m: &rpl_bytecode::Module, b: rpl_vm::BehId) -> bool {
    let owners = vm.owners(b);
    !owners.is_empty()
        && owners.iter().all(|o| {
            m.rules.iter().enumerate().any(|(ri, r)| {
                let ri = rpl_vm::RuleId(ri as u32);
                vm.rule_live(ri) && !owners.contains(&ri) && r.preempts.contains(&o.0)
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    #[test]
    fn scheduling_invariants_hold(g in gen()) {
        let a = run(&g);
        prop_assert!(a.violations.is_empty(), "{}\n{}\ntrace:\n{}", source(&g), a.violations.join("\n"), a.jsonl.iter().take(30).cloned().collect::<Vec<_>>().join("\n"));
        let b = run(&g);
        prop_assert_eq!(a.jsonl, b.jsonl, "the same inputs must give the same trace");
    }
}

/// A behaviour in an endless loop without `wait` delays neither timers,
/// dispatch nor other behaviours.
#[test]
fn a_runaway_behaviour_delays_nothing() {
    let src = "extern fn mark(n: int);
        var x: int = 0;
        @Go; @T every 50ms; @Ping (n: int);
        $Spin { loop { x += 1; } }
        $Pulse { loop { mark(1); wait 10ms; } }
        #@Go { join $Spin; join $Pulse; }
        #@T { emit Ping(7); }
        #@Ping(n) { }";
    let module = rpl_compiler::compile(src, "runaway.rpl")
        .expect("compiles")
        .module;
    let program = verify(module).expect("verifies");
    let m = program.module().clone();
    let mut l = Linker::new();
    l.func("mark", &[Type::Int], Type::Unit, |_| Ok(Value::Int(0)));
    let mut vm = Vm::new(
        program,
        l,
        Config {
            slice: 1_000,
            budget: 5_000,
            ..Config::default()
        },
    )
    .expect("links");
    let go = m.event("Go").expect("Go");
    let mut pulses = Vec::new();
    let mut timer_ticks = Vec::new();
    let mut pings = Vec::new();
    for tick in 0..100u64 {
        let inputs = TickInputs {
            events: if tick == 0 {
                vec![(go, vec![])]
            } else {
                vec![]
            },
            ..TickInputs::default()
        };
        let r = vm.tick(&inputs).expect("tick");
        assert!(r.stats.instructions <= 5_000);
        for rec in r.records {
            let j: Json = serde_json::from_str(&rec.to_json(&m)).expect("json");
            match (j["kind"].as_str(), j["event"].as_str(), j["fn"].as_str()) {
                (Some("call"), _, Some("mark")) => pulses.push(tick),
                (Some("event"), Some("T"), _) => timer_ticks.push(tick),
                (Some("rule"), Some("Ping"), _) if j["action"] == "activated" => pings.push(tick),
                _ => {}
            }
        }
    }
    // $Pulse marks once per wait 10ms: every tick.
    assert_eq!(pulses, (0..100).collect::<Vec<_>>());
    assert_eq!(timer_ticks, (1..20).map(|k| k * 5).collect::<Vec<_>>());
    assert_eq!(
        pings,
        timer_ticks
            .iter()
            .map(|t| t + 1)
            .filter(|&t| t < 100)
            .collect::<Vec<_>>()
    );
    assert!(
        matches!(vm.global(rpl_vm::GlobalId(0)), Some(Value::Int(n)) if *n >= 20_000),
        "the spinner kept running: {:?}",
        vm.global(rpl_vm::GlobalId(0))
    );
}
