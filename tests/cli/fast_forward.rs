//! Jumping over idle ticks (`Runner::advance_to`, `Vm::advance_to`) gives
//! the run that stepping every tick gives: the same records at the same
//! ticks, the same record file, for every example and conformance
//! scenario. (Each stepped idle tick is itself checked, in this debug
//! build, to trace nothing: `Vm::tick`.)

use rpl_harness::record::Recorder;
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;
use std::path::{Path, PathBuf};

fn runner(program: &Path, scenario: &Path) -> Runner {
    let src = std::fs::read_to_string(program).expect("program");
    let name = program.display().to_string();
    let module = rpl::compile(&src, &name).expect("compiles").module;
    let text = std::fs::read_to_string(scenario).expect("scenario");
    let sc = Scenario::parse(&text, &scenario.display().to_string(), &module).expect("parses");
    let verified = rpl::verify(module).expect("verifies");
    Runner::new(verified, sc, rpl::Config::default()).expect("links")
}

/// The trace (tick and JSON of each record), the record file, and how
/// many ticks ran one by one.
fn run(program: &Path, scenario: &Path, jump: bool) -> (Vec<String>, String, u64) {
    let mut r = runner(program, scenario);
    let total = r.ticks();
    let m = r.vm.module().clone();
    let mut rec = Recorder::start(Vec::new(), "p.rpl", &r).expect("memory");
    let mut lines = Vec::new();
    let mut stepped = 0;
    loop {
        if jump {
            let from = r.vm.tick_number();
            let to = r.advance_to(total);
            rec.idle(from, to).expect("memory");
        }
        if r.vm.tick_number() >= total {
            break;
        }
        let report = r.step();
        stepped += 1;
        for x in report.records {
            lines.push(format!("{} {}", x.tick, x.to_json(&m)));
        }
        rec.tick(&r).expect("memory");
    }
    assert!(r.errors.is_empty(), "{:?}", r.errors);
    let bytes = rec.finish(total).expect("memory");
    (lines, String::from_utf8(bytes).expect("utf-8"), stepped)
}

fn scenarios() -> Vec<(PathBuf, PathBuf)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for dir in ["examples", "spec/conformance"] {
        let mut ps: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .expect("dir")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "rpl"))
            .collect();
        ps.sort();
        for p in ps {
            let s = p.with_extension("toml");
            if s.exists() {
                out.push((p, s));
            }
        }
    }
    out
}

#[test]
fn jumping_over_idle_ticks_changes_nothing_in_the_run() {
    let mut jumped = 0;
    let mut n = 0;
    for (p, s) in scenarios() {
        // The case study is a day of 8.6 million ticks: stepped one by one
        // it is checked by the CLI tests against the recorded trace; here
        // the shorter scenarios are stepped both ways.
        if runner(&p, &s).ticks() > 2_000_000 {
            continue;
        }
        let (a, rec_a, all) = run(&p, &s, false);
        let (b, rec_b, ran) = run(&p, &s, true);
        assert_eq!(a, b, "{}: the trace differs", p.display());
        assert_eq!(rec_a, rec_b, "{}: the record differs", p.display());
        assert!(ran <= all, "{}", p.display());
        jumped += all - ran;
        n += 1;
    }
    assert!(n >= 20, "only {n} scenarios");
    assert!(jumped > 0, "no tick was jumped over");
}

/// A record of a jumped run replays, marks included, on a run long enough
/// to have marks (2^20 ticks apart).
#[test]
fn a_jumped_run_with_marks_replays() {
    let src = "@T every 10min; var n: int = 0; #@T { n += 1; }";
    let module = rpl::compile(src, "t.rpl").expect("compiles").module;
    let sc = Scenario::parse("[run]\nperiod = \"1ms\"\nfor = \"1h\"\n", "t.toml", &module)
        .expect("parses");
    let verified = rpl::verify(module).expect("verifies");
    let mut r = Runner::new(verified.clone(), sc, rpl::Config::default()).expect("links");
    let total = r.ticks();
    assert_eq!(total, 3_600_000);
    let mut rec = Recorder::start(Vec::new(), "t.rpl", &r).expect("memory");
    let mut stepped = 0;
    loop {
        let from = r.vm.tick_number();
        let to = r.advance_to(total);
        rec.idle(from, to).expect("memory");
        if to >= total {
            break;
        }
        r.step();
        rec.tick(&r).expect("memory");
        stepped += 1;
    }
    assert!(
        stepped < 100,
        "{stepped} ticks stepped for six timer events"
    );
    let text = String::from_utf8(rec.finish(total).expect("memory")).expect("utf-8");
    assert_eq!(text.matches("\"kind\":\"mark\"").count(), 3, "{text}");
    let record = rpl_harness::record::Record::parse(&text).expect("parses");
    record.replay(verified).expect("replays");
}
