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
