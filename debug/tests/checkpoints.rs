//! Moves from checkpoints show what moves from the run's start show: a
//! walk forwards and the same walk back meet the same positions with the
//! same snapshots, however often checkpoints are taken.

use rpl_debug::{Move, Pos, Session, Snapshot};
use rpl_harness::record::{record_run, Record};
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn session(every: u64) -> Session {
    let dir = format!("{ROOT}/tests/debug");
    let main = format!("{dir}/patrol.rpl");
    let text = std::fs::read_to_string(&main).expect("program");
    let (sources, diags) =
        rpl_compiler::sources::Sources::load_main(std::path::Path::new(&main), text);
    let module = rpl_compiler::compile_sources(&sources, diags)
        .expect("compiles")
        .module;
    let verified = rpl_vm::verify(module).expect("verifies");
    let sc = std::fs::read_to_string(format!("{dir}/patrol.toml")).expect("scenario");
    let sc = Scenario::parse(&sc, "patrol.toml", verified.module()).expect("parses");
    let mut runner = Runner::new(verified.clone(), sc, rpl_vm::Config::default()).expect("links");
    let rec = Record::parse(&record_run(&mut runner, "patrol.rpl").expect("runs")).expect("reads");
    let mut s = Session::new(verified, rec).expect("session");
    s.set_checkpoint_every(every);
    s
}

fn walk(s: &mut Session, n: usize) -> Vec<(Pos, Snapshot)> {
    let mut seen = vec![(s.pos(), s.snapshot().clone())];
    for _ in 0..n {
        s.forward(Move::StepIn).expect("steps");
        seen.push((s.pos(), s.snapshot().clone()));
    }
    seen
}

#[test]
fn forwards_and_back_meet_the_same_states_from_checkpoints() {
    let mut plain = session(u64::MAX);
    // Into $Patrol's thread: its first line.
    plain.forward(Move::StepIn).expect("steps");
    plain.forward(Move::StepIn).expect("steps");
    let at = plain.pos();
    let there = walk(&mut plain, 40);
    assert!(
        there.last().unwrap().0.tick > 300 / 10,
        "the walk crossed ticks"
    );
    for (every, max) in [(1, 1024), (3, 1024), (1, 4)] {
        let mut s = session(every);
        s.set_max_checkpoints(max);
        s.forward(Move::StepIn).expect("steps");
        s.forward(Move::StepIn).expect("steps");
        assert_eq!(s.pos(), at);
        let fwd = walk(&mut s, 40);
        assert_eq!(fwd, there, "forwards, a checkpoint every {every}");
        let (n, bytes) = s.checkpoints();
        assert!(
            n >= 3 && n <= max,
            "{n} checkpoints every {every}, at most {max}"
        );
        assert!(bytes > 0);
        // And back, one step at a time, from checkpoints.
        for want in there.iter().rev().skip(1) {
            s.back(Move::StepIn).expect("steps back");
            assert_eq!(
                (s.pos(), s.snapshot()),
                (want.0, &want.1),
                "back, every {every}"
            );
        }
    }
}

/// Over and out, both ways, against the stops a walk into every line
/// meets: `$Patrol` calls `advance` (two lines) from its loop's first line.
#[test]
fn over_and_out_skip_the_call_both_ways() {
    let mut s = session(3);
    s.forward(Move::StepIn).expect("steps");
    s.forward(Move::StepIn).expect("steps");
    let walk = walk(&mut s, 12);
    let depth = |p: &Snapshot| p.threads[0].frames.len();
    let line = |p: &Snapshot| {
        (
            p.threads[0].frames[0].name.clone(),
            p.threads[0].frames[0].line,
        )
    };
    // The first call: its caller's line, the callee's two, the caller's
    // line again after the return.
    let call = walk.iter().position(|w| depth(&w.1) == 2).expect("a call");
    let (caller, inner, ret) = (&walk[call - 1], &walk[call + 1], &walk[call + 2]);
    assert_eq!(depth(&caller.1), 1);
    assert_eq!(line(&inner.1).0, "advance");
    assert_eq!(depth(&ret.1), 1);
    let at = |s: &mut Session, p: Pos| s.goto(p).expect("goto");
    // Forwards: over the call from the caller, out of the callee.
    at(&mut s, caller.0);
    s.forward(Move::StepOver).expect("over");
    assert_eq!(s.pos(), ret.0, "over the call");
    at(&mut s, inner.0);
    s.forward(Move::StepOut).expect("out");
    assert_eq!(s.pos(), ret.0, "out of the callee");
    // Backwards: over the call from after it, out of the callee.
    at(&mut s, ret.0);
    s.back(Move::StepOver).expect("back over");
    assert_eq!(s.pos(), caller.0, "back over the call");
    at(&mut s, inner.0);
    s.back(Move::StepOut).expect("back out");
    assert_eq!(s.pos(), caller.0, "back out to the caller");
}
