//! A tick's wall time follows its instruction budget, whatever the values
//! (issue 32): one behaviour spends the whole budget (100,000 fuel units)
//! each tick on one kind of work, and the figure is the tick's time. Work
//! on records and lists is charged per value (`rpl_bytecode::work`), so a
//! tick of deep compares, copies, texts or global pushes costs about what
//! a tick of arithmetic does, not a multiple set by the values' size.
//! `cargo bench --bench work`.

use criterion::{criterion_group, criterion_main, Criterion};
use rpl::{Config, Linker, TickInputs, Value, Vm};
use std::hint::black_box;

/// The kinds of work, each a program whose `$W` loops on it forever once
/// `ready` is set (by `$Setup`; both are joined at the first tick).
const KINDS: [(&str, &str); 5] = [
    (
        "arithmetic",
        "var ready: bool = true;\n$Setup { }\n$W { wait until ready; let x = 0; loop { x = (x + 3) % 7; } }",
    ),
    (
        "compare [[int; 20]; 20]",
        "var a: [[int; 20]; 20] = [];\nvar b: [[int; 20]; 20] = [];\nvar ready: bool = false;\nvar same: int = 0;\n\
         $Setup { let i = 0; while i < 20 { let r: [int; 20] = []; let s: [int; 20] = []; let j = 0; while j < 20 { r.push(j); s.push(j); j += 1; } a.push(r); b.push(s); i += 1; } ready = true; }\n\
         $W { wait until ready; loop { if a == b { same += 1; } } }",
    ),
    (
        "copy [int; 1000]",
        "var g: [int; 1000] = [];\nvar ready: bool = false;\n\
         $Setup { let i = 0; while i < 1000 { g.push(i); i += 1; } ready = true; }\n\
         $W { wait until ready; loop { let c = g; c[0] = 1; } }",
    ),
    (
        "string([int; 200])",
        "var g: [int; 200] = [];\nvar ready: bool = false;\n\
         $Setup { let i = 0; while i < 200 { g.push(i); i += 1; } ready = true; }\n\
         $W { wait until ready; loop { let s = string(g); } }",
    ),
    (
        "pop and push [int; 65535]",
        "var g: [int; 65535] = [];\nvar ready: bool = false;\n\
         $Setup { let i = 0; while i < 65535 { g.push(i); i += 1; } ready = true; }\n\
         $W { wait until ready; loop { let x = g.pop(); g.push(x); } }",
    ),
];

/// A VM of `kind`'s program, its list built, `$W` joined and warm.
fn ready(program: &str) -> Vm {
    let src = format!("{program}\n@Go;\n#@Go {{ join $Setup; join $W; }}\n");
    let module = rpl::compile(&src, "work.rpl").expect("compiles").module;
    // One behaviour, given the whole budget as its slice.
    let config = Config {
        slice: 100_000,
        budget: 100_000,
        ..Config::default()
    };
    let mut vm = Vm::new(
        rpl::verify(module).expect("verifies"),
        Linker::new(),
        config,
    )
    .expect("links");
    let go = vm.module().event("Go").expect("@Go");
    let ready = vm
        .module()
        .globals
        .iter()
        .position(|g| g.name == "ready")
        .expect("ready") as u32;
    let mut inputs = TickInputs {
        events: vec![(go, vec![])],
        ..TickInputs::default()
    };
    for _ in 0..200 {
        vm.tick(&inputs).expect("tick");
        inputs = TickInputs::default();
        if vm.global(rpl::GlobalId(ready)) == Some(&Value::Int(1)) {
            break;
        }
    }
    // Two more: `$W` joined, then a full tick of it.
    for _ in 0..2 {
        vm.tick(&TickInputs::default()).expect("tick");
    }
    let used = vm
        .tick(&TickInputs::default())
        .expect("tick")
        .stats
        .instructions;
    assert!(
        used > 99_000,
        "{program}: a tick spent {used} of the 100,000 budget"
    );
    vm
}

fn work(c: &mut Criterion) {
    let mut g = c.benchmark_group("tick_of_100k_fuel");
    for (name, program) in KINDS {
        let mut vm = ready(program);
        let none = TickInputs::default();
        g.bench_function(name, |b| {
            b.iter(|| black_box(vm.tick(&none).expect("tick").stats.instructions))
        });
    }
    g.finish();
}

criterion_group!(benches, work);
criterion_main!(benches);
