//! Issue 32, item 1: every instruction is charged for its work, so a
//! tick's work follows its instruction budget. The findings of the third
//! hostile round, each as a program: a global list pushed and popped (it
//! was copied whole each time: ten behaviours made a 10 ms tick take
//! 2.7 s), two nested lists of distinct rows compared (9.3 s in one
//! handler), and the text of a list whose rows share one allocation (it
//! built 8 GB before the 1 MiB string limit was checked).

use rpl_bytecode::Value;
use rpl_vm::{verify, Config, Linker, State, TickInputs, Vm};

fn vm(src: &str, config: Config) -> Vm {
    let module = rpl_compiler::compile(src, "t.rpl")
        .expect("compiles")
        .module;
    Vm::new(verify(module).expect("verifies"), Linker::new(), config).expect("links")
}

/// `src` compiled, and the static bound of its `@Go` handler.
fn handler_bound(src: &str) -> (rpl_compiler::Compiled, u64) {
    let out = rpl_compiler::compile(src, "t.rpl").expect("compiles");
    let f = out
        .module
        .funcs
        .iter()
        .find(|f| f.name.contains("@Go"))
        .expect("the handler");
    let bound = u64::from(f.bound);
    (out, bound)
}

/// A tick and a slice big enough for a whole list's work in one tick.
fn roomy() -> Config {
    Config {
        budget: 1_000_000,
        slice: 1_000_000,
        ..Config::default()
    }
}

fn go(vm: &Vm) -> TickInputs {
    let e = vm.module().event("Go").expect("@Go");
    TickInputs {
        events: vec![(e, vec![])],
        ..TickInputs::default()
    }
}

fn global(vm: &Vm, name: &str) -> i64 {
    let g = vm
        .module()
        .globals
        .iter()
        .position(|g| g.name == name)
        .expect("global");
    match vm.global(rpl_vm::GlobalId(g as u32)) {
        Some(Value::Int(n)) => *n,
        other => panic!("{name}: {other:?}"),
    }
}

/// Ten behaviours popping and pushing a full global `[int; 65535]`: each
/// operation is done in place, so a tick of the default budget (100,000)
/// runs thousands of them, not one or two as when each copied the list.
#[test]
fn global_push_and_pop_work_in_place() {
    let mut src = String::from(
        "var big: [int; 65535] = [];\nvar ops: int = 0;\n@Go;\n@Full;\n\
         $Fill { let i = 0; while i < 65535 { big.push(i); i += 1; } emit Full; }\n",
    );
    for k in 0..10 {
        src.push_str(&format!(
            "$Churn{k} {{ loop {{ let x = big.pop(); big.push(x + 1); ops += 1; }} }}\n"
        ));
    }
    src.push_str("#@Go { join $Fill; }\n#@Full {");
    for k in 0..10 {
        src.push_str(&format!(" join $Churn{k};"));
    }
    src.push_str(" }\n");
    let config = Config {
        tick_stats: true,
        ..Config::default()
    };
    let mut vm = vm(&src, config.clone());
    let mut inputs = go(&vm);
    let mut ticks = 0;
    while global(&vm, "ops") == 0 {
        vm.tick(&inputs).expect("tick");
        inputs = TickInputs::default();
        ticks += 1;
        assert!(ticks < 100, "the list never filled");
    }
    let before = global(&vm, "ops");
    let used = vm
        .tick(&TickInputs::default())
        .expect("tick")
        .stats
        .instructions;
    let done = global(&vm, "ops") - before;
    assert!(used <= config.budget);
    assert!(
        done > 5_000,
        "{done} pop-and-push rounds in a tick of {used} instructions"
    );
}

/// Comparing two `[[int; 200]; 200]` whose rows are distinct allocations
/// visits 40,201 values: charged as such, more than a behaviour's slice of
/// 10,000, so it faults at once (its behaviour alone) instead of running
/// for seconds; with a slice that holds it, it runs, each compare charged
/// its work.
#[test]
fn a_deep_compare_is_charged_per_value_it_visits() {
    let src = "var a: [[int; 200]; 200] = [];\nvar b: [[int; 200]; 200] = [];\nvar same: int = 0;\n\
        @Go;\n@Built;\n\
        $Build { let i = 0; while i < 200 { let r: [int; 200] = []; let j = 0; while j < 200 { r.push(j); j += 1; } a.push(r); let s: [int; 200] = []; let k = 0; while k < 200 { s.push(k); k += 1; } b.push(s); i += 1; } emit Built; }\n\
        $Compare { loop { if a == b { same += 1; } } }\n\
        $Other { loop { wait 10ms; } }\n\
        #@Go { join $Build; join $Other; }\n#@Built { join $Compare; }\n";
    for (slice, faults) in [(10_000u64, true), (100_000, false)] {
        let config = Config {
            slice,
            budget: 200_000,
            ..Config::default()
        };
        let mut vm = vm(src, config.clone());
        let m = vm.module().clone();
        let compare = vm.module().behaviour("Compare").expect("$Compare");
        let other = vm.module().behaviour("Other").expect("$Other");
        let mut inputs = go(&vm);
        let mut records = String::new();
        for _ in 0..60 {
            let r = vm.tick(&inputs).expect("tick");
            inputs = TickInputs::default();
            assert!(r.stats.instructions <= config.budget);
            for rec in r.records.iter() {
                records.push_str(&rec.to_json(&m));
                records.push('\n');
            }
        }
        if faults {
            assert_eq!(vm.state(compare), State::Faulted, "{records}");
            assert!(
                records.contains("passes the 10000 instructions its thread may run at once"),
                "{records}"
            );
            assert_eq!(global(&vm, "same"), 0);
        } else {
            assert_ne!(vm.state(compare), State::Faulted, "{records}");
            let same = global(&vm, "same");
            // Each compare costs 40,201 of the budget: a few a tick.
            assert!(same > 0 && same < 60 * 5, "{same}");
        }
        assert_ne!(
            vm.state(other),
            State::Faulted,
            "a fault stops its own behaviour only"
        );
    }
}

/// The text of a list of 1,000 rows that share one row of 1,000 strings of
/// 100 bytes would be 100 MB: it is built within the string room and the
/// fuel, and stops there, never past them.
#[test]
fn the_text_of_shared_rows_stops_at_its_limits() {
    let src = "var m: [[string; 1000]; 1000] = [];\nvar done: int = 0;\n\
        @Go;\n@Built;\n\
        $Build { let s = \"0123456789\"; let t = s + s + s + s + s + s + s + s + s + s; let r: [string; 1000] = []; let j = 0; while j < 1000 { r.push(t); j += 1; } let i = 0; while i < 1000 { m.push(r); i += 1; } emit Built; }\n\
        $Show { let text = string(m); done = 1; }\n\
        #@Go { join $Build; }\n#@Built { join $Show; }\n";
    for (slice, why) in [
        (10_000u64, "passes the 10000 instructions"),
        (2_000_000, "string memory limit exceeded"),
    ] {
        let config = Config {
            slice,
            budget: slice.max(100_000),
            ..Config::default()
        };
        let mut vm = vm(src, config);
        let m = vm.module().clone();
        let show = vm.module().behaviour("Show").expect("$Show");
        let mut inputs = go(&vm);
        let mut records = String::new();
        for _ in 0..100 {
            let r = vm.tick(&inputs).expect("tick");
            inputs = TickInputs::default();
            for rec in r.records.iter() {
                records.push_str(&rec.to_json(&m));
                records.push('\n');
            }
            if vm.state(show) == State::Faulted {
                break;
            }
        }
        assert_eq!(vm.state(show), State::Faulted, "{records}");
        assert!(records.contains(why), "{why}:\n{records}");
    }
}

/// The static bound of bounded code counts what its instructions may
/// charge: a handler comparing two `[[int; 10]; 10]` is bounded by the
/// 111 values a compare may visit, and one comparing two
/// `[[int; 1000]; 1000]` passes the bounded budget (warning W0422), as
/// it would at run time. The verifier recomputes the same bound.
#[test]
fn the_static_bound_counts_the_work() {
    for (n, warned) in [(10, false), (1000, true)] {
        let src = format!(
            "var a: [[int; {n}]; {n}] = [];\nvar b: [[int; {n}]; {n}] = [];\nvar same: int = 0;\n@Go;\n\
             #@Go {{ if a == b {{ same += 1; }} }}\n"
        );
        let (out, bound) = handler_bound(&src);
        let deep = 1 + n * (1 + n);
        assert!(
            bound > deep && bound < deep + 40,
            "bound {} for a compare of {deep} values",
            bound
        );
        let w = out.warnings.iter().any(|d| d.code.as_str() == "W0422");
        assert_eq!(w, warned, "{:?}", out.warnings);
        verify(out.module).expect("the verifier computes the same bound");
    }
}

/// Issue 36, item 3: `insert` and `remove` are charged by the elements
/// they move, `index_of` by the elements it compares, so the static bound
/// of a handler counts them at the list's capacity; at run time an
/// `insert` at the front of a long list costs its length, at the back
/// nothing past its unit.
#[test]
fn list_methods_are_charged_by_the_elements_they_touch() {
    let n = 5000;
    let src = format!(
        "var xs: [int; {n}] = [];\n@Go;\n\
         #@Go {{ xs.insert(0, 1); let i = xs.index_of(7); xs.remove(0); }}\n"
    );
    let (out, bound) = handler_bound(&src);
    // Insert: a copy and a move (2n); Find: up to n + 1 visits; Remove:
    // another 2n; the copies of the global in and out besides.
    assert!(
        bound >= 5 * n,
        "bound {} for two moves and a search of {n}",
        bound
    );
    verify(out.module).expect("the verifier computes the same bound");

    // At run time: a behaviour fills a list at the back, then inserts at
    // the front, each tick measured by its instruction count.
    let src = format!(
        "@Go;\n$Fill {{ let xs: [int; {n}] = []; let k = 0;\n\
         while k < {m} {{ xs.insert(xs.len(), k); k += 1; }}\n\
         wait 10ms; xs.insert(0, 1); wait 10ms; let v = xs.remove(0); }}\n\
         #@Go {{ join $Fill; }}\n",
        m = n - 1
    );
    let mut vm = vm(&src, roomy());
    let at_back = vm.tick(&go(&vm)).expect("fill").stats.instructions;
    let front = vm.tick(&TickInputs::default()).expect("insert at 0");
    let front = front.stats.instructions;
    let removed = vm.tick(&TickInputs::default()).expect("remove 0");
    let removed = removed.stats.instructions;
    // Filling at the back moves nothing: a few instructions a round.
    assert!(at_back < 10 * n, "{at_back}");
    // At the front every element moves: the list's length in work.
    assert!(front >= n - 1 && front < n + 20, "insert at 0: {front}");
    assert!(removed >= n - 1 && removed < n + 20, "remove 0: {removed}");
    assert_eq!(vm.state(rpl_vm::BehId(0)), State::Finished);
}

/// `sort` costs `n × bits(n)` of its length whatever the order (so the
/// charge does not depend on the sort's implementation), and the static
/// bound counts it at the list's capacity.
#[test]
fn a_sort_is_charged_by_its_length() {
    let cap = 4096u64;
    let src = format!("var xs: [int; {cap}] = [];\n@Go;\n#@Go {{ xs.sort(); }}\n");
    let (out, bound) = handler_bound(&src);
    let units = rpl_bytecode::work::sort_units(cap);
    assert_eq!(units, cap * 13);
    assert!(bound >= units, "bound {bound}");
    verify(out.module).expect("the verifier computes the same bound");

    // At run time: the same cost for a sorted and a reversed list.
    let cost = |descending: bool| {
        let fill = if descending { "1000 - k" } else { "k" };
        let src = format!(
            "@Go;\n$S {{ let xs: [int; 1000] = []; let k = 0;\n\
             while k < 1000 {{ xs.push({fill}); k += 1; }}\n\
             wait 10ms; xs.sort(); wait 10ms; }}\n#@Go {{ join $S; }}\n"
        );
        let mut vm = vm(&src, roomy());
        vm.tick(&go(&vm)).expect("fill");
        vm.tick(&TickInputs::default())
            .expect("sort")
            .stats
            .instructions
    };
    let (up, down) = (cost(false), cost(true));
    assert_eq!(up, down, "the order does not change the charge");
    let units = rpl_bytecode::work::sort_units(1000);
    assert!(up >= units && up < units + 10, "{up} for {units}");
}

/// `sort_by_key` is stable: of 64 records in three keys, those with equal
/// keys keep the order they had (an unstable sort reorders some of them
/// at this size).
#[test]
fn sort_by_key_keeps_equal_keys_in_their_order() {
    let src = "type Job = { pos: int, key: int };\n@Go;\n\
        $S { let jobs: [Job; 64] = []; let k = 0;\n\
          while k < 64 { jobs.push(Job { pos: k, key: (k * 37) % 3 }); k += 1; }\n\
          jobs.sort_by_key(key);\n\
          let bad = 0; let i = 1;\n\
          while i < 64 {\n\
            let p = jobs[i - 1];\n\
            let q = jobs[i];\n\
            if p.key > q.key || (p.key == q.key && p.pos > q.pos) { bad += 1; }\n\
            i += 1;\n\
          }\n\
          log(format(\"out of order: {}\", bad)); }\n\
        #@Go { join $S; }\n";
    let mut vm = vm(src, roomy());
    let inputs = go(&vm);
    let lines = crate::common::tick_lines(&mut vm, &inputs);
    assert!(
        lines.iter().any(|l| l.contains("out of order: 0")),
        "{lines:#?}"
    );
}

/// `slice`, `min`, `index_of` and `clear` on a list of 3,000 are each
/// charged about its length at run time (one tick each, measured by the
/// tick's instruction count).
#[test]
fn reading_and_emptying_a_list_is_charged_per_element() {
    let n = 3000u64;
    let src = format!(
        "@Go;\n$S {{ let xs: [int; {n}] = []; let k = 0;\n\
         while k < {n} {{ xs.push(k); k += 1; }}\n\
         wait 10ms; let part = xs.slice(0, {n});\n\
         wait 10ms; let lo = xs.min();\n\
         wait 10ms; let where_ = xs.index_of(-1);\n\
         wait 10ms; xs.clear();\n\
         wait 10ms; }}\n#@Go {{ join $S; }}\n"
    );
    let mut vm = vm(&src, roomy());
    vm.tick(&go(&vm)).expect("fill");
    for what in ["slice", "min", "index_of", "clear"] {
        let used = vm
            .tick(&TickInputs::default())
            .expect(what)
            .stats
            .instructions;
        assert!(used >= n && used < n + 20, "{what}: {used} for {n}");
    }
}

/// The bounded map: a lookup is charged the steps of its binary search,
/// an insert at the front of a full map the pairs it moves; the static
/// bound of a handler counts both at the map's capacity.
#[test]
fn map_methods_are_charged_by_the_pairs_they_touch() {
    let n = 4000;
    let src = format!(
        "var m: {{int: int; {n}}} = {{}};\nvar found: int = 0;\n@Go;\n\
         #@Go {{ m.insert(-1, 1); if m.contains_key(7) {{ found += 1; }} let gone = m.remove(-1); }}\n"
    );
    let (out, bound) = handler_bound(&src);
    // Insert and remove: a copy and a move each (2n), besides the search.
    assert!(bound >= 4 * n, "bound {} for two moves of {n}", bound);
    verify(out.module).expect("the verifier computes the same bound");

    // At run time: fill with keys 0..n-1 (each at the back), then one
    // insert of a key before all of them, then a lookup.
    let src = format!(
        "@Go;\n$Fill {{ let m: {{int: int; {n}}} = {{}}; let k = 0;\n\
         while k < {m} {{ m.insert(k, k); k += 1; }}\n\
         wait 10ms; m.insert(-1, 0); wait 10ms; let v = m.get({m} - 1); }}\n\
         #@Go {{ join $Fill; }}\n",
        m = n - 1
    );
    let mut vm = vm(&src, roomy());
    let fill = vm.tick(&go(&vm)).expect("fill").stats.instructions;
    let front = vm
        .tick(&TickInputs::default())
        .expect("insert at the front");
    let front = front.stats.instructions;
    let get = vm
        .tick(&TickInputs::default())
        .expect("get")
        .stats
        .instructions;
    // Each insert at the back moves nothing: its search and a few
    // instructions a round.
    assert!(fill < 25 * n, "{fill}");
    // At the front every pair moves.
    assert!(
        front >= n - 1 && front < n + 40,
        "insert at the front: {front}"
    );
    // A lookup is the bits of the length, not the length.
    assert!(get < 40, "get: {get}");
    assert_eq!(vm.state(rpl_vm::BehId(0)), State::Finished);
}
