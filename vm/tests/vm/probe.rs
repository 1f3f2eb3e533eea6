//! A probe watches a run instruction by instruction and pauses it: the run
//! does what an unprobed one does, and a pause sees the paused thread.

use crate::common::vm_of;
use rpl_vm::probe::{Pause, Probe, Runner};
use rpl_vm::{Config, TickInputs};
use std::sync::{Arc, Mutex};

const SRC: &str = "
var total: int = 0;
fn twice(x: int) -> int { let y = x * 2; return y; }
@Tick every 10ms;
@Big;
$Count { loop { total = total + twice(1); if total == 42 { emit Big; } wait 10ms; } }
$Report { let seen = total; wait 10ms; }
#@Tick { join $Count; }
#@Big { join $Report; }
";

type Paused = (Runner, Vec<(String, u32)>, Option<u32>);

#[derive(Default)]
struct Seen {
    steps: u64,
    entered: Vec<Runner>,
    /// At each pause: who, each frame's (function name, pc), the global.
    pauses: Vec<Paused>,
}

/// Pauses before every `every`-th instruction.
struct Every {
    every: u64,
    seen: Arc<Mutex<Seen>>,
}

impl Probe for Every {
    fn enter(&mut self, who: Runner) {
        self.seen.lock().unwrap().entered.push(who);
    }
    fn step(&mut self, _func: u32, _pc: u32, _depth: usize) -> bool {
        let mut s = self.seen.lock().unwrap();
        s.steps += 1;
        self.every != 0 && s.steps % self.every == 0
    }
    fn paused(&mut self, at: &Pause<'_>) {
        let m = at.vm.module();
        let frames = at
            .thread
            .frames()
            .map(|f| (m.funcs[f.func as usize].name.clone(), f.pc))
            .collect();
        let total = match at.vm.global(rpl_vm::GlobalId(0)) {
            Some(rpl_bytecode::Value::Int(n)) => Some(*n as u32),
            _ => None,
        };
        self.seen
            .lock()
            .unwrap()
            .pauses
            .push((at.who, frames, total));
    }
}

fn run(every: Option<u64>) -> (Vec<String>, u64, Arc<Mutex<Seen>>) {
    let mut vm = vm_of(SRC, Config::default());
    let seen = Arc::new(Mutex::new(Seen::default()));
    if let Some(every) = every {
        vm.set_probe(Some(Box::new(Every {
            every,
            seen: seen.clone(),
        })));
    }
    let none = TickInputs::default();
    let mut lines = Vec::new();
    let mut instructions = 0;
    for _ in 0..40 {
        let m = vm.module().clone();
        let r = vm.tick(&none).expect("tick");
        instructions += r.stats.instructions + r.stats.bounded_instructions;
        lines.extend(r.records.iter().map(|x| x.to_json(&m)));
    }
    (lines, instructions, seen)
}

#[test]
fn a_probed_run_is_the_unprobed_run_and_each_instruction_is_asked_once() {
    let (plain, n, _) = run(None);
    assert!(n > 200, "{n} instructions");
    for every in [0, 1, 2, 7] {
        let (probed, m, seen) = run(Some(every));
        assert_eq!(probed, plain, "pausing every {every}");
        assert_eq!(m, n, "the same instructions, pausing every {every}");
        let s = seen.lock().unwrap();
        assert_eq!(s.steps, n, "each instruction asked once, every {every}");
        if let Some(pauses) = n.checked_div(every) {
            assert_eq!(s.pauses.len() as u64, pauses);
        }
        assert!(
            s.entered.contains(&Runner::Bounded),
            "the detector and rules"
        );
        assert!(s.entered.contains(&Runner::Behaviour(0)), "$Count");
    }
}

#[test]
fn a_pause_sees_the_thread_its_frames_and_the_globals() {
    let (_, _, seen) = run(Some(1));
    let s = seen.lock().unwrap();
    // Inside `twice`, called from `$Count`: two frames, the outer at its
    // call.
    let inside = s
        .pauses
        .iter()
        .find(|(who, frames, _)| *who == Runner::Behaviour(0) && frames.len() == 2)
        .expect("a pause inside twice");
    assert_eq!(inside.1[0].0, "$Count");
    assert_eq!(inside.1[1].0, "twice");
    let vm = vm_of(SRC, Config::default());
    let body = vm
        .module()
        .funcs
        .iter()
        .find(|f| f.name == "$Count")
        .expect("$Count");
    let call = body.code[inside.1[0].1 as usize];
    assert_eq!(call.name(), "Call", "the outer frame is at its call");
    // The global as it was at each pause: it only grows, by 2 a tick.
    let totals: Vec<u32> = s.pauses.iter().filter_map(|p| p.2).collect();
    assert!(totals.windows(2).all(|w| w[0] <= w[1]));
    assert!(totals.last().copied().unwrap_or(0) >= 40);
    // `$Report` ran once `total > 40`: it was paused in its body.
    let report = s
        .pauses
        .iter()
        .any(|(who, f, _)| f.first().is_some_and(|x| x.0 == "$Report") && *who != Runner::Bounded);
    assert!(report);
}
