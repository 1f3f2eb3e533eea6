//! Scenario files as `spec/scenario.md` documents them: each documented
//! case, run through the library's `Runner` and checked tick by tick.

use rpl::trace::Body;
use rpl::{State, Value};
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;

const SRC: &str = r#"
sensor level: float;
@Ask(n: int);
@Walk(x: float);
extern fn ask(n: int) -> int;
extern async fn walk_to(x: float) -> bool;
$Asker(n: int) { log("ask", n, ask(n)); }
$Walker(x: float) { let ok = walk_to(x); log("walked", x, ok); }
#@Ask(n) { join $Asker(n); }
#@Walk(x) { join $Walker(x); }
"#;

fn runner(scenario: &str) -> Runner {
    let module = rpl::compile(SRC, "s.rpl").expect("compiles").module;
    let sc = Scenario::parse(scenario, "s.toml", &module).expect("a good scenario");
    let program = rpl::verify(module).expect("verifies");
    Runner::new(program, sc, rpl::Config::default()).expect("links")
}

/// Runs every tick; the log lines with the tick they were logged in.
fn logs(r: &mut Runner) -> Vec<(u64, String)> {
    let mut out = Vec::new();
    for _ in 0..r.ticks() {
        for rec in r.step().records {
            if let Body::Log { text, .. } = &rec.body {
                out.push((rec.tick, text.clone()));
            }
        }
    }
    out
}

/// The value of sensor `level` after each tick.
fn levels(r: &mut Runner) -> Vec<f64> {
    (0..r.ticks())
        .map(|_| {
            r.step();
            match r.vm.sensor_value(rpl::SensorId(0)) {
                Some(Value::Float(x)) => *x,
                other => panic!("{other:?}"),
            }
        })
        .collect()
}

const HEAD: &str = "[run]\nperiod = \"10ms\"\nticks = 8\n";

#[test]
fn a_returns_list_gives_one_value_per_call_and_the_last_repeats() {
    let mut r = runner(&format!(
        "{HEAD}[externs.ask]\nreturns = [10, 20]\n\
         [[at]]\nt = \"0ms\"\nemit = \"Ask\"\nargs = [1]\n\
         [[at]]\nt = \"10ms\"\nemit = \"Ask\"\nargs = [2]\n\
         [[at]]\nt = \"20ms\"\nemit = \"Ask\"\nargs = [3]\n"
    ));
    let got: Vec<String> = logs(&mut r).into_iter().map(|(_, l)| l).collect();
    assert_eq!(got, ["ask 1 10", "ask 2 20", "ask 3 20"]);
}

#[test]
fn a_ramp_overwrites_a_set_on_the_next_tick() {
    // The ramp runs from 0 ms to 70 ms; the set at 30 ms holds for its own
    // tick only, then the ramp's value is back.
    let mut r = runner(&format!(
        "{HEAD}[sensors]\nlevel = 0.0\n\
         [[ramp]]\nsensor = \"level\"\nfrom = 0.0\nto = 70.0\nstart = \"0ms\"\nend = \"70ms\"\n\
         [[at]]\nt = \"30ms\"\nset = {{ level = 100.0 }}\n"
    ));
    let l = levels(&mut r);
    assert_eq!(l[2], 20.0);
    assert_eq!(l[3], 30.0, "the ramp's value of the same tick wins too");
    assert_eq!(l[4], 40.0);
    // Without the ramp the set holds.
    let mut r = runner(&format!(
        "{HEAD}[sensors]\nlevel = 0.0\n[[at]]\nt = \"30ms\"\nset = {{ level = 100.0 }}\n"
    ));
    assert_eq!(levels(&mut r)[3..], [100.0; 5]);
}

#[test]
fn of_overlapping_ramps_the_later_one_wins() {
    let mut r = runner(&format!(
        "{HEAD}[[ramp]]\nsensor = \"level\"\nfrom = 0.0\nto = 70.0\nstart = \"0ms\"\nend = \"70ms\"\n\
         [[ramp]]\nsensor = \"level\"\nfrom = 1000.0\nto = 1020.0\nstart = \"20ms\"\nend = \"40ms\"\n"
    ));
    let l = levels(&mut r);
    assert_eq!(l[1], 10.0, "before the second ramp");
    assert_eq!(
        l[2..5],
        [1000.0, 1010.0, 1020.0],
        "the later ramp in the file"
    );
    // One tick past its end it still gives its end value (so that the
    // sensor lands on `to`); then the first ramp is the only one.
    assert_eq!(l[5], 1020.0);
    assert_eq!(l[6], 60.0);
}

#[test]
fn an_at_between_ticks_lands_on_the_next_tick() {
    // 25 ms is between ticks 2 (20 ms) and 3 (30 ms): it lands on tick 3.
    let mut r = runner(&format!(
        "{HEAD}[sensors]\nlevel = 0.0\n[[at]]\nt = \"25ms\"\nset = {{ level = 1.0 }}\n"
    ));
    let l = levels(&mut r);
    assert_eq!(l[..4], [0.0, 0.0, 0.0, 1.0]);
    // An injected event is dispatched in the tick it lands on.
    let mut r = runner(&format!(
        "{HEAD}[[at]]\nt = \"25ms\"\nemit = \"Ask\"\nargs = [7]\n"
    ));
    assert_eq!(logs(&mut r), [(3, "ask 7 0".to_owned())]);
}

#[test]
fn actions_after_the_end_are_listed_with_their_lines() {
    let module = rpl::compile(SRC, "s.rpl").expect("compiles").module;
    let text = format!(
        "{HEAD}[[at]]\nt = \"70ms\"\nemit = \"Ask\"\nargs = [1]\n\n[[at]]\nt = \"80ms\"\nemit = \"Ask\"\nargs = [2]\n"
    );
    let sc = Scenario::parse(&text, "s.toml", &module).expect("parses");
    // 8 ticks: 0..=70 ms; the entry at 80 ms (the second, line 10) is past.
    assert_eq!(sc.after_the_end(8), [(1, 10, 80_000)]);
    assert_eq!(sc.after_the_end(9), []);
}

#[test]
fn durations_can_depend_on_the_arguments() {
    // 1 s plus 2 s a unit of `x`: walk_to(0.5) takes 2 s, walk_to(3.0) 7 s.
    let mut r = runner(
        "[run]\nperiod = \"100ms\"\nfor = \"10s\"\n\
         [externs.walk_to]\ntakes = \"1s\"\ntakes_per_unit = \"2s\"\nreturns = true\n\
         [[at]]\nt = \"0s\"\nemit = \"Walk\"\nargs = [3.0]\n",
    );
    let got = logs(&mut r);
    assert_eq!(got.len(), 1);
    // Joined at tick 0, back 7 s (70 ticks) later.
    assert_eq!(got[0], (70, "walked 3.0 true".to_owned()));
    let mut r = runner(
        "[run]\nperiod = \"100ms\"\nfor = \"10s\"\n\
         [externs.walk_to]\ntakes = \"1s\"\ntakes_per_unit = \"2s\"\nreturns = true\n\
         [[at]]\nt = \"0s\"\nemit = \"Walk\"\nargs = [0.5]\n",
    );
    assert_eq!(logs(&mut r)[0].0, 20);
}

#[test]
fn when_cases_answer_calls_with_their_arguments() {
    let mut r = runner(
        "[run]\nperiod = \"100ms\"\nfor = \"10s\"\n\
         [externs.walk_to]\ntakes = \"1s\"\nreturns = true\n\
         [[externs.walk_to.when]]\nargs = [9.0]\ntakes = \"3s\"\nreturns = false\n\
         [externs.ask]\nreturns = 1\n\
         [[externs.ask.when]]\nargs = [5]\nreturns = 50\n\
         [[at]]\nt = \"0s\"\nemit = \"Walk\"\nargs = [9.0]\n\
         [[at]]\nt = \"5s\"\nemit = \"Walk\"\nargs = [2.0]\n\
         [[at]]\nt = \"0s\"\nemit = \"Ask\"\nargs = [5]\n\
         [[at]]\nt = \"1s\"\nemit = \"Ask\"\nargs = [6]\n",
    );
    let got = logs(&mut r);
    assert_eq!(
        got,
        [
            (0, "ask 5 50".to_owned()),
            (10, "ask 6 1".to_owned()),
            (30, "walked 9.0 false".to_owned()),
            (60, "walked 2.0 true".to_owned()),
        ]
    );
}

#[test]
fn scripted_failures_fault_the_caller_and_nothing_else() {
    let mut r = runner(
        "[run]\nperiod = \"100ms\"\nfor = \"5s\"\n\
         [externs.ask]\nreturns = [1, 2, 3]\nfail_calls = [2]\nfailure = \"sensor offline\"\n\
         [externs.walk_to]\nreturns = true\n\
         [[externs.walk_to.when]]\nargs = [4.0]\nfails = \"blocked by a door\"\n\
         [[at]]\nt = \"0s\"\nemit = \"Ask\"\nargs = [1]\n\
         [[at]]\nt = \"1s\"\nemit = \"Ask\"\nargs = [2]\n\
         [[at]]\nt = \"2s\"\nemit = \"Ask\"\nargs = [3]\n\
         [[at]]\nt = \"0s\"\nemit = \"Walk\"\nargs = [4.0]\n",
    );
    let mut faults = Vec::new();
    let mut lines = Vec::new();
    let module = r.vm.module().clone();
    for _ in 0..r.ticks() {
        for rec in r.step().records {
            match &rec.body {
                Body::Log { text, .. } => lines.push(text.clone()),
                Body::Fault { .. } => faults.push(rec.to_json(&module)),
                _ => {}
            }
        }
    }
    // The second call of `ask` failed; the first and third did not, and
    // the third got the third result (a failed call still counts).
    assert_eq!(lines, ["ask 1 1", "ask 3 3"]);
    assert_eq!(faults.len(), 2, "{faults:#?}");
    assert!(
        faults.iter().any(|f| f.contains("sensor offline")),
        "{faults:#?}"
    );
    assert!(
        faults.iter().any(|f| f.contains("blocked by a door")),
        "{faults:#?}"
    );
    let walker = r.vm.behaviour("Walker").expect("declared");
    assert_eq!(r.vm.state(walker.id()), State::Faulted);
}

#[test]
fn bad_extern_scripts_name_the_key_and_line() {
    let module = rpl::compile(SRC, "s.rpl").expect("compiles").module;
    let cases = [
        (
            "[externs.ask]\ntakes_per_unit = \"1s\"\n",
            2,
            "externs.ask.takes_per_unit",
            "not async",
        ),
        (
            "[externs.walk_to]\nunit_arg = 0\n",
            2,
            "externs.walk_to.unit_arg",
            "goes with `takes_per_unit`",
        ),
        (
            "[externs.walk_to]\ntakes_per_unit = \"1s\"\nunit_arg = 3\n",
            3,
            "externs.walk_to.unit_arg",
            "takes 1 argument",
        ),
        (
            "[externs.ask]\nfail_calls = [0]\n",
            2,
            "externs.ask.fail_calls[0]",
            "call number",
        ),
        (
            "[[externs.ask.when]]\nargs = [1, 2]\n",
            2,
            "externs.ask.when[0].args",
            "takes 1 argument(s), 2 given",
        ),
        (
            "[[externs.ask.when]]\nargs = [\"x\"]\n",
            2,
            "externs.ask.when[0].args[0]",
            "expected an int",
        ),
        (
            "[[externs.ask.when]]\nargs = [1]\n\ntakes = \"1s\"\n",
            4,
            "externs.ask.when[0].takes",
            "not async",
        ),
        (
            "[[externs.ask.when]]\nreturns = 1\n",
            1,
            "externs.ask.when[0]",
            "needs `args`",
        ),
        (
            "[externs.ask]\nretruns = 1\n",
            2,
            "externs.ask.retruns",
            "unknown key",
        ),
    ];
    for (text, line, key, want) in cases {
        let e = Scenario::parse(text, "s.toml", &module).expect_err(text);
        assert_eq!((e.line, e.key.as_str()), (line, key), "{text}: {e}");
        assert!(e.message.contains(want), "{text}: {e}");
    }
}

#[test]
fn messages_read_as_english() {
    let module = rpl::compile("$A {}", "s.rpl").expect("compiles").module;
    let e = Scenario::parse("[sensors]\nlevel = 1.0\n", "s.toml", &module).expect_err("no sensors");
    assert!(e.message.ends_with("(it has none)"), "{e}");
    let module = rpl::compile(SRC, "s.rpl").expect("compiles").module;
    let e = Scenario::parse("[sensors]\nlevel = \"x\"\n", "s.toml", &module).expect_err("a float");
    assert!(e.message.contains("expected a float"), "{e}");
    let e = Scenario::parse(
        "[[at]]\nt = \"0s\"\nemit = \"Ask\"\nargs = [1.5]\n",
        "s.toml",
        &module,
    )
    .expect_err("an int");
    assert!(e.message.contains("expected an int"), "{e}");
    let d = rpl::check("@E(a: int, b: int);\n#@E(a, b, c) { }\n").diagnostics;
    assert!(
        d.iter()
            .any(|d| d.message.ends_with("but 3 bindings are given")),
        "{d:?}"
    );
    let d = rpl::check("@E;\n#@E(a) { }\n").diagnostics;
    assert!(
        d.iter()
            .any(|d| d.message == "`@E` carries 0 values, but 1 binding is given"),
        "{d:?}"
    );
}

/// Issue 32, item 8: 40,000 `[[at]]` tables parse in linear time (each
/// entry's line was counted from the file's start: 26.9 s), and an error
/// in the last one still names its line.
#[test]
fn many_timed_changes_parse_in_linear_time() {
    let m = rpl_compiler::compile("sensor battery: float;\n", "p.rpl")
        .unwrap()
        .module;
    let mut text = String::new();
    for i in 0..40_000 {
        text.push_str(&format!(
            "[[at]]\nt = \"{}ms\"\nset = {{ battery = 0.5 }}\n",
            i
        ));
    }
    let t = std::time::Instant::now();
    let sc = rpl_harness::scenario::Scenario::parse(&text, "s.toml", &m).unwrap();
    assert_eq!(sc.at.len(), 40_000);
    text.push_str("[[at]]\nt = \"nope\"\nset = { battery = 0.5 }\n");
    let e = rpl_harness::scenario::Scenario::parse(&text, "s.toml", &m).unwrap_err();
    assert_eq!(e.line, 120_002, "{e}");
    assert!(
        t.elapsed() < std::time::Duration::from_secs(20),
        "{:?}",
        t.elapsed()
    );
}

/// Issue 32, item 8: the library's public fields cannot panic it: a
/// scenario with a zero period, one made for another program, and a
/// start time at the edge of `i64`.
#[test]
fn public_fields_that_panicked_are_errors_or_harmless() {
    const SRC: &str = "sensor level: float;\nextern async fn go() -> bool;\n";
    let m = rpl_compiler::compile(SRC, "a.rpl").unwrap().module;
    let mut sc = Scenario::parse(
        "[externs.go]\ntakes = \"1s\"\nreturns = true\n",
        "s.toml",
        &m,
    )
    .unwrap();
    assert_eq!(sc.externs.len(), 1);
    let mut zero = sc.clone();
    zero.period_us = 0;
    let _ = zero.ticks(); // no division by zero
                          // As if made for a program with an extern #5, which this one lacks.
    let script = sc.externs.remove(&rpl::ExternId(0)).unwrap();
    sc.externs.insert(rpl::ExternId(5), script);
    let p = rpl::from_source(SRC, "a.rpl").unwrap();
    let e = Runner::new(p, sc, rpl::Config::default())
        .err()
        .expect("refused");
    assert!(e.to_string().contains("extern #5"), "{e}");
    // A start at i64::MAX is not a time of day: refused, naming the
    // field (`Config::check`), where it once risked an overflow.
    let p = rpl::from_source("@T every 1s;\n$B { }\n#@T { join $B; }\n", "b.rpl").unwrap();
    let config = rpl::Config {
        start_us: i64::MAX,
        ..rpl::Config::default()
    };
    let e = rpl::Vm::new(p, rpl::Linker::new(), config)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("`start_us`"), "{e}");
}
