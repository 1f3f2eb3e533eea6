//! `Config::trace`: an essential trace is the full trace with only its
//! essential records kept (faults, logs, budget, tick_stats, and the
//! rule records of a dropped or faulted occurrence), tick by tick, and
//! the run it traces is the same run.

use rpl_bytecode::Value;
use rpl_vm::{Config, Linker, TickInputs, Trace, Vm};

const SRC: &str = "
    extern fn drive(v: float);
    sensor d: int;
    var n: int = 0;
    @Go; @Stop; @Nested;
    $Run { loop { n += 1; drive(1.0); log(\"n {n}\"); wait 10ms; } }
    $Bad { let z = 10 / (n - n); }
    $Other { wait until n > 2; emit Stop; }
    #@Go { join $Run; join $Other; join $Bad; @Stop { quit $Run; } }
    #@Go { @Nested { log(\"never\"); } }
";

fn run(trace: Trace) -> (Vec<Vec<String>>, Value) {
    let program = rpl_vm::verify(
        rpl_compiler::compile(SRC, "t.rpl")
            .expect("compiles")
            .module,
    )
    .expect("verifies");
    let mut l = Linker::new();
    l.allow_missing = true;
    let config = Config {
        trace,
        tick_stats: true,
        ..Config::default()
    };
    let mut vm = Vm::new(program, l, config).expect("links");
    vm.set_invariant_checks(true);
    let module = vm.module().clone();
    let ev = |vm: &Vm, name: &str| vm.event(name).expect("event");
    let (go, nested) = (ev(&vm, "Go"), ev(&vm, "Nested"));
    let mut ticks = Vec::new();
    for t in 0..12 {
        let mut i = TickInputs::default();
        if t == 0 || t == 2 {
            i.emit(go, vec![]);
        }
        if t == 4 {
            i.emit(nested, vec![]);
        }
        let r = vm.tick(&i).expect("tick");
        ticks.push(r.records.iter().map(|x| x.to_json(&module)).collect());
    }
    (ticks, vm.global(rpl_vm::GlobalId(0)).cloned().expect("n"))
}

#[test]
fn an_essential_trace_is_the_full_one_filtered() {
    let (full, n_full) = run(Trace::Full);
    let (essential, n_essential) = run(Trace::Essential);
    assert_eq!(n_full, n_essential, "the same run");
    let keep = |line: &String| {
        ["\"fault\"", "\"budget\"", "\"tick_stats\""]
            .iter()
            .any(|k| line.contains(&format!("\"kind\":{k}")))
            // A log line is traced as a call of `log`.
            || line.contains("\"kind\":\"call\",\"behaviour\":\"Run\",\"fn\":\"log\"")
            || ["ignored_live", "not_armed", "faulted"]
                .iter()
                .any(|a| line.contains(&format!("\"action\":\"{a}\"")))
    };
    for (t, (f, e)) in full.iter().zip(&essential).enumerate() {
        let filtered: Vec<&String> = f.iter().filter(|l| keep(l)).collect();
        assert_eq!(filtered, e.iter().collect::<Vec<_>>(), "tick {t}");
    }
    let all: Vec<&String> = essential.iter().flatten().collect();
    for what in [
        "\"kind\":\"fault\"",
        "\"fn\":\"log\"",
        "ignored_live",
        "not_armed",
    ] {
        assert!(
            all.iter().any(|l| l.contains(what)),
            "{what} kept: {all:#?}"
        );
    }
    let full_all: Vec<&String> = full.iter().flatten().collect();
    for what in [
        "\"kind\":\"state\"",
        "\"fn\":\"drive\"",
        "\"kind\":\"emit\"",
    ] {
        assert!(full_all.iter().any(|l| l.contains(what)), "{what} in full");
        assert!(!all.iter().any(|l| l.contains(what)), "{what} not kept");
    }
}
