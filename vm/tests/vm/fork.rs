//! A fork of a VM runs on exactly as the original does: the same trace,
//! the same work charged (a write to a shared aggregate copies first and
//! pays for it, so a fork that shared objects with its original would pay
//! where the original does not), the same memory.

use crate::common::vm_of;
use rpl_vm::{Config, Linker, TickInputs, Vm};

const SRC: &str = r#"
type P = { x: float, tag: string };
var path: [P; 64] = [];
var names: string = "";
var total: int = 0;
@Tick every 10ms;
@Seen(p: P);
$Walk {
    loop {
        let last = P { x: 0.0, tag: "start" };
        if path.len() > 0 { last = path[path.len() - 1]; }
        last.x = last.x + 1.5;
        last.tag = last.tag + "+";
        if path.len() < 60 { path.push(last); } else { path[total % 60] = last; }
        let copy = path;
        copy[0].x = -1.0;
        names = names + "n";
        if len(names) > 40 { names = ""; }
        total = total + 1;
        emit Seen(last);
        wait 20ms;
    }
}
$Count(p: P) { total = total + len(p.tag); }
#@Tick { join $Walk; }
#@Seen(p) { join $Count(p); }
"#;

fn step(vm: &mut Vm) -> (Vec<String>, u64, u64, rpl_vm::Memory) {
    let m = vm.module().clone();
    let r = vm.tick(&TickInputs::default()).expect("tick");
    let lines = r.records.iter().map(|x| x.to_json(&m)).collect();
    let (i, b) = (r.stats.instructions, r.stats.bounded_instructions);
    (lines, i, b, vm.memory())
}

#[test]
fn a_fork_at_any_tick_runs_on_as_the_original() {
    let mut vm = vm_of(SRC, Config::default());
    let mut forks = Vec::new();
    let mut saw_records = 0;
    for k in 0..80 {
        if k % 7 == 0 {
            let f = vm.fork(Linker::new()).expect("forks");
            assert_eq!(f.memory(), vm.memory(), "memory at the fork, tick {k}");
            forks.push((k, f));
        }
        let want = step(&mut vm);
        saw_records += want.0.len();
        for (at, f) in &mut forks {
            assert_eq!(step(f), want, "the fork made at tick {at}, on tick {k}");
        }
    }
    assert!(saw_records > 100, "{saw_records} records");
    // Dropping the original leaves its forks whole.
    let mut last = forks.pop().expect("a fork").1;
    let mut again = last.fork(Linker::new()).expect("forks");
    drop(vm);
    drop(forks);
    for _ in 0..20 {
        assert_eq!(step(&mut last), step(&mut again));
    }
}
