//! Compiled programs verify and compute what the language says.

use rpl_bytecode::{Type, Value};
use rpl_vm::{verify, CallError, FaultKind, Instance, Limits, Linker};

fn instance(src: &str) -> Instance {
    let c = rpl_compiler::compile(src, "test.rpl").unwrap_or_else(|d| panic!("{d:?}"));
    let v = verify(c.module).unwrap_or_else(|e| panic!("{e}"));
    let mut l = Linker::new();
    l.allow_missing = true;
    Instance::new(v, l, Limits::default()).expect("links")
}

fn call(src: &str, f: &str, args: &[Value]) -> Result<Option<Value>, CallError> {
    instance(src).call(f, args)
}

fn int(v: i64) -> Value {
    Value::Int(v)
}

#[test]
fn every_corpus_program_and_example_verifies() {
    for dir in ["../tests/programs/ok", "../examples"] {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
        for e in std::fs::read_dir(&root).expect("dir") {
            let p = e.expect("entry").path();
            if p.extension().is_none_or(|x| x != "rpl") {
                continue;
            }
            let (sources, load) = rpl_compiler::sources::Sources::load_in(
                &p,
                std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")),
            )
            .expect("read");
            let c = rpl_compiler::compile_sources(&sources, load)
                .unwrap_or_else(|d| panic!("{}: {d:?}", p.display()));
            if let Err(e) = verify(c.module) {
                panic!("{}: {e}", p.display());
            }
        }
    }
}

#[test]
fn fib() {
    let src = "fn fib(n: int) -> int { if n < 2 { return n; } return fib(n - 1) + fib(n - 2); }";
    assert_eq!(call(src, "fib", &[int(20)]), Ok(Some(int(6765))));
}

#[test]
fn loops_break_continue() {
    let src = "fn f(n: int) -> int {
        let total = 0;
        for i in 0..n { if i % 3 == 0 { continue; } total += i; if total > 1000 { break; } }
        let j = 0;
        while j < 10 { j += 3; }
        loop { j += 1; if j > 20 { break; } }
        return total * 100 + j;
    }";
    // 0..10 without multiples of 3: 1+2+4+5+7+8 = 27; j: 12 -> 21.
    assert_eq!(call(src, "f", &[int(10)]), Ok(Some(int(2721))));
}

#[test]
fn floats_durations_strings() {
    let src = r#"
        fn f(x: float) -> float { return x * 2 + 0.5; }
        fn d(a: duration) -> duration { return a * 1.5 + 10ms - a / 2; }
        fn r(a: duration, b: duration) -> float { return a / b; }
        fn s(n: int) -> string { return "n=" + string(n) + " " + string(1.5s) + " " + string(1h30min); }
        fn cmp(a: string, b: string) -> bool { return a < b && a != b && !(a == b); }
        fn t() -> bool { return 2 > 1 && 1 >= 1 && 1.5 >= 1.5 && !(1 > 2); }
    "#;
    assert_eq!(
        call(src, "f", &[Value::Float(1.25)]),
        Ok(Some(Value::Float(3.0)))
    );
    assert_eq!(call(src, "d", &[int(1_000_000)]), Ok(Some(int(1_010_000))));
    assert_eq!(
        call(src, "r", &[int(3_000_000), int(2_000_000)]),
        Ok(Some(Value::Float(1.5)))
    );
    assert_eq!(
        call(src, "s", &[int(7)]),
        Ok(Some(Value::from("n=7 1s500ms 1h30min")))
    );
    assert_eq!(
        call(src, "cmp", &[Value::from("a"), Value::from("b")]),
        Ok(Some(int(1)))
    );
    assert_eq!(call(src, "t", &[]), Ok(Some(int(1))));
}

#[test]
fn globals_persist_between_calls() {
    let src = "var count: int = 40; fn bump() -> int { count += 1; return count; }";
    let mut vm = instance(src);
    assert_eq!(vm.call("bump", &[]), Ok(Some(int(41))));
    assert_eq!(vm.call("bump", &[]), Ok(Some(int(42))));
}

#[test]
fn short_circuit_does_not_evaluate_the_right_side() {
    let src = "var hits: int = 0;
        fn side() -> bool { hits += 1; return true; }
        fn f(a: bool) -> int { let x = a && side(); let y = a || side(); return hits; }";
    assert_eq!(call(src, "f", &[int(0)]), Ok(Some(int(1))));
    assert_eq!(call(src, "f", &[int(1)]), Ok(Some(int(1))));
}

#[test]
fn assigning_a_short_circuit_to_a_local_it_reads() {
    let src = "fn f(a: bool, b: bool) -> bool { let x = b; x = a && x; return x; }";
    assert_eq!(call(src, "f", &[int(1), int(1)]), Ok(Some(int(1))));
    assert_eq!(call(src, "f", &[int(1), int(0)]), Ok(Some(int(0))));
}

fn fault(src: &str, f: &str, args: &[Value]) -> FaultKind {
    match call(src, f, args) {
        Err(CallError::Fault(x)) => x.kind,
        other => panic!("expected a fault, got {other:?}"),
    }
}

#[test]
fn faults_are_values() {
    assert_eq!(
        fault("fn f(a: int) -> int { return 10 / a; }", "f", &[int(0)]),
        FaultKind::DivisionByZero
    );
    assert_eq!(
        fault("fn f(a: int) -> int { return 10 % a; }", "f", &[int(0)]),
        FaultKind::DivisionByZero
    );
    assert_eq!(
        fault(
            "fn f(a: int) -> int { return a + 1; }",
            "f",
            &[int(i64::MAX)]
        ),
        FaultKind::Overflow
    );
    assert_eq!(
        fault(
            "fn f(a: int) -> int { return a * a; }",
            "f",
            &[int(1 << 40)]
        ),
        FaultKind::Overflow
    );
    assert_eq!(
        fault("fn f(a: int) -> int { return -a; }", "f", &[int(i64::MIN)]),
        FaultKind::Overflow
    );
    assert_eq!(
        fault(
            "fn f(a: int) -> int { return a / -1; }",
            "f",
            &[int(i64::MIN)]
        ),
        FaultKind::Overflow
    );
    assert_eq!(
        call(
            "fn f(a: int) -> int { return a % -1; }",
            "f",
            &[int(i64::MIN)]
        ),
        Ok(Some(int(0)))
    );
    assert_eq!(
        fault("fn f(n: int) -> int { return f(n + 1); }", "f", &[int(0)]),
        FaultKind::CallDepth
    );
    assert!(matches!(
        fault(
            "fn f(x: float) -> int { return int(x); }",
            "f",
            &[Value::Float(f64::NAN)]
        ),
        FaultKind::Conversion(_)
    ));
    assert!(matches!(
        fault(
            "fn f(d: duration) -> duration { return d * 1e300; }",
            "f",
            &[int(1)]
        ),
        FaultKind::Overflow
    ));
    assert_eq!(
        fault("fn f() { assert(false, \"boom\"); }", "f", &[]),
        FaultKind::Assert("boom".into())
    );
}

#[test]
fn a_fault_names_its_line() {
    match call(
        "fn f(a: int) -> int {\n  let x = 1;\n  return x / a;\n}",
        "f",
        &[int(0)],
    ) {
        Err(CallError::Fault(f)) => {
            assert_eq!(f.line, Some(3));
            assert_eq!(f.to_string(), "division by zero in `f` at line 3");
        }
        other => panic!("{other:?}"),
    }
}

/// An instance of `module` whose strings may take `bytes` at most.
fn with_strings_of(module: rpl_bytecode::module::Module, bytes: usize) -> Instance {
    let limits = Limits {
        string_bytes: bytes,
        ..Limits::default()
    };
    Instance::new(verify(module).expect("verifies"), Linker::new(), limits).expect("links")
}

#[test]
fn string_memory_is_limited() {
    let src = r#"fn grow(n: int) -> int { let s = "xxxxxxxxxx"; for i in 0..n { s = s + s; } return len(s); }"#;
    let c = rpl_compiler::compile(src, "t").expect("compiles");
    let mut vm = with_strings_of(c.module, 10_000);
    assert_eq!(vm.call("grow", &[int(5)]), Ok(Some(int(320))));
    match vm.call("grow", &[int(30)]) {
        Err(CallError::Fault(f)) => assert_eq!(f.kind, FaultKind::StringLimit),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        vm.string_bytes(),
        0,
        "every string was freed with its thread"
    );
}

#[test]
fn a_chain_of_concatenations_is_made_once_and_limited() {
    // `s + "-" + s + "."`: one `ConcatN`, not three `Concat`s.
    let src = r#"fn grow(n: int) -> int { let s = "xxxxxxxxxx"; for i in 0..n { s = s + "-" + s + "."; } return len(s); }
fn parts(a: string, b: int) -> string { return "<" + a + (string(b) + ">") + a; }"#;
    let c = rpl_compiler::compile(src, "t").expect("compiles");
    let listing = rpl_bytecode::disasm::disassemble(&c.module);
    assert_eq!(listing.matches("ConcatN").count(), 2, "{listing}");
    assert!(!listing.contains("Concat "), "{listing}");
    let mut vm = with_strings_of(c.module, 10_000);
    // 10, 22, 46, 94, 190.
    assert_eq!(vm.call("grow", &[int(4)]), Ok(Some(int(190))));
    assert_eq!(
        vm.call("parts", &[Value::from("ab"), int(7)]),
        Ok(Some(Value::from("<ab7>ab")))
    );
    match vm.call("grow", &[int(30)]) {
        Err(CallError::Fault(f)) => assert_eq!(f.kind, FaultKind::StringLimit),
        other => panic!("{other:?}"),
    }
    assert_eq!(vm.string_bytes(), 0, "every string was freed");
}

#[test]
fn a_long_chain_is_made_in_groups_of_sixteen_pieces() {
    // 40 pieces: 16, then the text so far and 15 more, then it and 9.
    let pieces: Vec<String> = (0..40)
        .map(|i| {
            if i % 2 == 0 {
                format!("string({i} + n)")
            } else {
                format!("\"{}\"", char::from(b'a' + (i % 26) as u8))
            }
        })
        .collect();
    let src = format!(
        "fn f(n: int) -> string {{ return {}; }}",
        pieces.join(" + ")
    );
    let c = rpl_compiler::compile(&src, "t").expect("compiles");
    let listing = rpl_bytecode::disasm::disassemble(&c.module);
    assert_eq!(listing.matches("ConcatN").count(), 3, "{listing}");
    let want: String = (0..40)
        .map(|i| {
            if i % 2 == 0 {
                (i + 100).to_string()
            } else {
                char::from(b'a' + (i % 26) as u8).to_string()
            }
        })
        .collect();
    let mut vm = with_strings_of(c.module, Limits::default().string_bytes);
    assert_eq!(
        vm.call("f", &[int(100)]),
        Ok(Some(Value::from(want.as_str())))
    );
}

#[test]
fn a_record_read_only_by_its_fields_is_unpacked_and_keeps_its_value() {
    let src = r#"type Pose = { x: float, y: float, tag: string }
fn near(given: [Pose; 4], px: float) -> float {
    let best = 1000.0;
    let xs = given;
    for i in 0..xs.len() {
        let p = xs[i];
        xs[i].x = 99.0;
        let d = p.x - px;
        if d * d < best { best = d * d; }
    }
    return best;
}
fn whole(xs: [Pose; 4]) -> float { let p = xs[0]; let q = p; return q.x; }
fn written(xs: [Pose; 4]) -> float { let p = xs[0]; p.x = 2.0; return p.x; }
fn pushed(xs: [Pose; 4]) -> int { let p = xs[1]; return len(p.tag) + int(p.y); }
fn past(xs: [Pose; 4]) -> float { let p = xs[7]; return p.x; }
fn each(xs: [Pose; 4]) -> float { let s = 0.0; for p in xs { s += p.x * p.y; } return s; }"#;
    let c = rpl_compiler::compile(src, "t").expect("compiles");
    let listing = rpl_bytecode::disasm::disassemble(&c.module);
    let body = |name: &str| -> String {
        let at = listing.find(&format!("`{name}`")).expect("the function");
        listing[at..].split("\n\n").next().unwrap_or("").to_owned()
    };
    // Only by its fields: one Unpack, its fields named as locals.
    assert!(body("near").contains("Unpack"), "{}", body("near"));
    assert!(body("near").contains("`p.x` float"), "{}", body("near"));
    assert!(body("pushed").contains("Unpack"), "{}", body("pushed"));
    // A loop variable too: `for p in xs`.
    assert!(body("each").contains("Unpack"), "{}", body("each"));
    assert!(!body("each").contains("Index"), "{}", body("each"));
    // Read whole, or written: the record is copied out as before.
    for f in ["whole", "written"] {
        assert!(!body(f).contains("Unpack"), "{}", body(f));
        assert!(body(f).contains("Index"), "{}", body(f));
    }
    let pose = |x: f64, y: f64, tag: &str| {
        Value::Agg(rpl_bytecode::Agg::unmetered(
            vec![Value::Float(x), Value::Float(y), Value::from(tag)],
            3,
        ))
    };
    let xs = Value::Agg(rpl_bytecode::Agg::unmetered(
        vec![pose(1.0, 2.0, "a"), pose(4.0, 5.0, "bcd")],
        4,
    ));
    let mut vm = with_strings_of(c.module, Limits::default().string_bytes);
    // `p` is the element as it was at the `let`: writing the list after
    // does not change it.
    assert_eq!(
        vm.call("near", &[xs.clone(), Value::Float(3.0)]),
        Ok(Some(Value::Float(1.0)))
    );
    assert_eq!(
        vm.call("whole", std::slice::from_ref(&xs)),
        Ok(Some(Value::Float(1.0)))
    );
    assert_eq!(
        vm.call("written", std::slice::from_ref(&xs)),
        Ok(Some(Value::Float(2.0)))
    );
    assert_eq!(
        vm.call("pushed", std::slice::from_ref(&xs)),
        Ok(Some(int(8)))
    );
    assert_eq!(
        vm.call("each", std::slice::from_ref(&xs)),
        Ok(Some(Value::Float(22.0)))
    );
    match vm.call("past", &[xs]) {
        Err(CallError::Fault(f)) => {
            assert_eq!(f.kind, FaultKind::IndexOutOfRange { index: 7, len: 2 });
            assert_eq!(f.line, Some(16));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn externs_link_by_name_and_signature() {
    let src = "extern fn double(x: int) -> int; fn f(a: int) -> int { return double(a) + 1; }";
    let c = rpl_compiler::compile(src, "t").expect("compiles");
    let v = verify(c.module).expect("verifies");
    let mut l = Linker::new();
    l.func("double", &[Type::Int], Type::Int, |a| match a {
        [Value::Int(x)] => Ok(Value::Int(x * 2)),
        _ => Err("bad".into()),
    });
    let mut vm = Instance::new(v.clone(), l, Limits::default()).expect("links");
    assert_eq!(vm.call("f", &[int(20)]), Ok(Some(int(41))));

    let missing = Instance::new(v.clone(), Linker::new(), Limits::default())
        .err()
        .expect("missing");
    assert_eq!(
        missing.to_string(),
        "the program needs extern `double` (fn(int) -> int), which the host does not provide"
    );
    let mut wrong = Linker::new();
    wrong.func("double", &[Type::Float], Type::Int, |_| Ok(Value::Int(0)));
    let e = Instance::new(v.clone(), wrong, Limits::default())
        .err()
        .expect("mismatch");
    assert!(
        e.to_string()
            .contains("declares fn(int) -> int but the host provides fn(float) -> int"),
        "{e}"
    );

    let mut liar = Linker::new();
    liar.func("double", &[Type::Int], Type::Int, |_| Ok(Value::Float(1.0)));
    let mut vm = Instance::new(v, liar, Limits::default()).expect("links");
    assert!(
        matches!(vm.call("f", &[int(1)]), Err(CallError::Fault(f)) if matches!(f.kind, FaultKind::ExternResult { .. }))
    );
}

/// Found by the scheduling proptest: a body ending in `wait until` jumped
/// past its last instruction (the verifier caught it).
#[test]
fn a_body_ending_in_wait_until_verifies() {
    let src = "sensor flag: bool; @Go; $B { wait until flag; } #@Go { join $B; }";
    let c = rpl_compiler::compile(src, "t").expect("compiles");
    verify(c.module).expect("verifies");
    let src = "fn f(x: int) -> int { while x > 0 { return 1; } return 0; } $B { loop { if true { break; } } }";
    verify(rpl_compiler::compile(src, "t").expect("compiles").module).expect("verifies");
}

#[test]
fn emitting_past_the_queue_limit_faults() {
    use rpl_vm::{Config, TickInputs, Vm};
    let src = "@E; @Go; $Flood { loop { emit E; } } #@Go { join $Flood; }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let limits = Limits {
        queued_events: 100,
        ..Limits::default()
    };
    let mut vm = Vm::new(
        verify(module).expect("verifies"),
        l,
        Config {
            limits,
            ..Config::default()
        },
    )
    .expect("links");
    let go = vm.module().event("Go").expect("Go");
    let lines = crate::common::tick_lines(&mut vm, &host_event(go));
    crate::common::assert_fault_line(&lines, "too many events");
    assert_eq!(vm.state(rpl_vm::BehId(0)), rpl_vm::State::Faulted);
    // The hundred events it did queue are dispatched next tick; the VM runs on.
    let lines = crate::common::tick_lines(&mut vm, &TickInputs::default());
    let events = lines
        .iter()
        .filter(|l| l.contains(r#""event":"E""#))
        .count();
    assert_eq!(events, 100);
}

#[test]
fn the_thread_limit_is_checked_when_the_vm_is_built() {
    use rpl_vm::{Config, LinkError, Vm};
    let src = "$A { } $B { } $C { }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let v = verify(module).expect("verifies");
    let config = Config {
        limits: Limits {
            threads: 2,
            ..Limits::default()
        },
        ..Config::default()
    };
    match Vm::new(v.clone(), Linker::new(), config) {
        Err(LinkError::Limit {
            count: 3, limit: 2, ..
        }) => {}
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("three behaviours passed a limit of two"),
    }
    assert!(Vm::new(v, Linker::new(), Config::default()).is_ok());
}

#[test]
fn late_completions_are_ignored_and_unknown_tickets_refused() {
    use rpl_bytecode::Type;
    use rpl_vm::{Config, HostError, TickInputs, Vm};
    let src = "extern async fn walk() -> bool; @Go; @Stop; $W { walk(); } #@Go { join $W; @Stop { quit $W; } }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let mut l = Linker::new();
    l.async_func("walk", &[], Type::Bool);
    let mut vm = Vm::new(verify(module).expect("verifies"), l, Config::default()).expect("links");
    let (go, stop) = (
        vm.module().event("Go").expect("Go"),
        vm.module().event("Stop").expect("Stop"),
    );
    let r = vm.tick(&host_event(go)).expect("tick");
    let ticket = r.async_calls[0].ticket;
    let r = vm.tick(&host_event(stop)).expect("tick");
    assert_eq!(r.cancelled, [ticket]);
    // The host did not see the cancellation in time: its completion is late, not wrong.
    let late = TickInputs {
        completions: vec![(ticket, Ok(Value::Int(1)))],
        ..TickInputs::default()
    };
    assert!(vm.tick(&late).is_ok());
    let bogus = TickInputs {
        completions: vec![(999, Ok(Value::Int(1)))],
        ..TickInputs::default()
    };
    assert_eq!(vm.tick(&bogus).err(), Some(HostError::NoSuchTicket(999)));
    // The next ticket has not been issued yet either.
    let next = TickInputs {
        completions: vec![(ticket + 1, Ok(Value::Int(1)))],
        ..TickInputs::default()
    };
    assert_eq!(
        vm.tick(&next).err(),
        Some(HostError::NoSuchTicket(ticket + 1))
    );
}

/// An async extern the host does not provide completes by itself in the
/// next tick, with its type's zero (semantics §2.3). A behaviour quit in
/// that tick never runs again; the other runs on.
#[test]
fn unprovided_async_externs_complete_next_tick_and_cancel_alone() {
    use rpl_vm::{Config, State};
    let src = "extern async fn go() -> int; extern fn mark(n: int); @Start; @Stop;
        $A { let x = go(); mark(x + 1); }
        $B { let y = go(); mark(y + 2); }
        #@Start { join $A; join $B; }
        #@Stop { quit $A; }";
    let mut vm = sched_vm(src, Config::default());
    let m = vm.module().clone();
    let (start, stop) = (
        m.event("Start").expect("Start"),
        m.event("Stop").expect("Stop"),
    );
    let r = vm.tick(&host_event(start)).expect("tick");
    assert!(r.async_calls.is_empty(), "the host provides neither");
    // Both completions arrive before dispatch; $A is quit there, before it
    // runs, and $B goes on with its zero.
    let r = vm.tick(&host_event(stop)).expect("tick");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&m)).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains(r#""fn":"mark","args":[2]"#)),
        "{lines:#?}"
    );
    assert!(
        !lines.iter().any(|l| l.contains(r#""args":[1]"#)),
        "{lines:#?}"
    );
    assert_eq!(vm.state(rpl_vm::BehId(0)), State::Quit);
    assert_eq!(vm.state(rpl_vm::BehId(1)), State::Finished);
}

/// A completion of the wrong type is refused before anything of the tick
/// is applied; the same ticket then completes with the right type.
#[test]
fn a_completion_of_the_wrong_type_is_refused() {
    use rpl_bytecode::Type;
    use rpl_vm::{Config, HostError, State, TickInputs, Vm};
    let src = "extern async fn walk() -> bool; var got: bool = false; @Go; $W { got = walk(); } #@Go { join $W; }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let mut l = Linker::new();
    l.async_func("walk", &[], Type::Bool);
    let mut vm = Vm::new(verify(module).expect("verifies"), l, Config::default()).expect("links");
    let go = vm.module().event("Go").expect("Go");
    let r = vm.tick(&host_event(go)).expect("tick");
    let ticket = r.async_calls[0].ticket;
    for wrong in [
        Value::Int(2),
        Value::Float(1.0),
        Value::Str(rpl_bytecode::Str::unmetered("yes")),
    ] {
        let bad = TickInputs {
            completions: vec![(ticket, Ok(wrong))],
            ..TickInputs::default()
        };
        assert_eq!(
            vm.tick(&bad).err(),
            Some(HostError::CompletionType {
                ticket,
                ty: Type::Bool
            })
        );
    }
    assert_eq!(
        vm.state(rpl_vm::BehId(0)),
        State::Waiting,
        "nothing of a refused tick applied"
    );
    let good = TickInputs {
        completions: vec![(ticket, Ok(Value::Int(1)))],
        ..TickInputs::default()
    };
    vm.tick(&good).expect("the right type is accepted");
    assert_eq!(vm.state(rpl_vm::BehId(0)), State::Finished);
    assert_eq!(vm.global(rpl_vm::GlobalId(0)), Some(&Value::Int(1)));
}

/// Runnable behaviours the tick budget does not reach are counted in
/// `tick_stats.skipped`, and they are the lowest in order.
#[test]
fn behaviours_the_budget_misses_are_counted_as_skipped() {
    use rpl_vm::{Config, Vm};
    let src = "var n: int = 0; @Go;
        $A { loop { n += 1; } } $B { loop { n += 1; } } $C { loop { n += 1; } }
        #@Go { join $A; join $B; join $C; }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let config = Config {
        slice: 1_000,
        budget: 1_500,
        tick_stats: true,
        ..Config::default()
    };
    let mut vm = Vm::new(verify(module).expect("verifies"), Linker::new(), config).expect("links");
    let m = vm.module().clone();
    let go = m.event("Go").expect("Go");
    let r = vm.tick(&host_event(go)).expect("tick");
    // A spends its slice (1000), B the 500 left; C is skipped.
    assert_eq!(r.stats.instructions, 1_500);
    assert_eq!(r.stats.budget_left, 0);
    assert_eq!(r.stats.threads_run, 2);
    assert_eq!(r.stats.skipped, 1);
    let last = r.records.last().expect("tick_stats").to_json(&m);
    assert!(last.contains("\"kind\":\"tick_stats\""), "{last}");
    assert!(last.contains("\"skipped\":1"), "{last}");
    // With a budget of one slice, two of the three are skipped.
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let config = Config {
        slice: 1_000,
        budget: 1_000,
        ..Config::default()
    };
    let mut vm = Vm::new(verify(module).expect("verifies"), Linker::new(), config).expect("links");
    let r = vm.tick(&host_event(go)).expect("tick");
    assert_eq!((r.stats.threads_run, r.stats.skipped), (1, 2));
}

/// The host's view of the scheduler: state, level, joining rule, resource
/// holder and live rules, as a program moves through them.
#[test]
fn the_vm_reports_states_levels_holders_and_live_rules() {
    use rpl_vm::{Config, State, TickInputs, Vm};
    let src = "resource arm; @Go; @Low; @Stop;
        $Lift uses arm { wait 50ms; }
        $Hold uses arm { wait 50ms; }
        #(>(Low)) @Go { join $Lift; @Stop { quit $Lift; } }
        #@Low { join $Hold; }";
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let config = Config {
        period_us: 2_500,
        budget: 7_777,
        ..Config::default()
    };
    let mut vm = Vm::new(
        verify(module).expect("verifies"),
        Linker::new(),
        config.clone(),
    )
    .expect("links");
    assert_eq!(vm.config(), &config);
    let m = vm.module().clone();
    let ev = |n: &str| m.event(n).expect("event");
    let (lift, hold) = (
        m.behaviour("Lift").expect("Lift"),
        m.behaviour("Hold").expect("Hold"),
    );
    assert_eq!(vm.state(lift), State::Inactive);
    assert_eq!(vm.joined_by(lift), None);
    assert!(!vm.rule_live(rpl_vm::RuleId(0)) && !vm.rule_live(rpl_vm::RuleId(1)));
    vm.tick(&TickInputs {
        events: vec![(ev("Low"), vec![]), (ev("Go"), vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    // Go's rule (level 1) is above Low's: Lift holds the arm, Hold waits.
    assert!(vm.rule_live(rpl_vm::RuleId(0)) && vm.rule_live(rpl_vm::RuleId(1)));
    assert_eq!((vm.level(lift), vm.level(hold)), (1, 0));
    assert_eq!(
        (vm.joined_by(lift), vm.joined_by(hold)),
        (Some(rpl_vm::RuleId(0)), Some(rpl_vm::RuleId(1)))
    );
    assert_eq!(vm.holder(rpl_vm::ResourceId(0)), Some(lift));
    assert_eq!(vm.state(lift), State::Waiting);
    assert_eq!(vm.state(hold), State::Preempted);
    assert_eq!(vm.holder(rpl_vm::ResourceId(1)), None, "no such resource");
    assert_eq!(
        vm.state(rpl_vm::BehId(99)),
        State::Inactive,
        "no such behaviour"
    );
    vm.tick(&TickInputs {
        events: vec![(ev("Stop"), vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    // Lift quit: its rule ends, the arm goes to Hold.
    assert_eq!(vm.state(lift), State::Quit);
    assert_eq!(vm.joined_by(lift), None);
    assert!(!vm.rule_live(rpl_vm::RuleId(0)) && vm.rule_live(rpl_vm::RuleId(1)));
    assert_eq!(vm.holder(rpl_vm::ResourceId(0)), Some(hold));
    assert_eq!(vm.tick_number(), 2);
}

/// `TickInputs::clear` empties every list, so a host that reuses one
/// buffer does not feed a tick's inputs to the next.
#[test]
fn clearing_tick_inputs_empties_them() {
    use rpl_vm::TickInputs;
    let mut i = TickInputs {
        sensors: vec![(rpl_vm::SensorId(0), Value::Int(1))],
        events: vec![(rpl_vm::EventId(1), vec![])],
        completions: vec![(1, Ok(Value::Int(0)))],
    };
    i.clear();
    assert_eq!(i, TickInputs::default());
}

/// Inputs that inject event `e`, with no values, and nothing else.
fn host_event(e: rpl_vm::EventId) -> rpl_vm::TickInputs {
    rpl_vm::TickInputs {
        events: vec![(e, vec![])],
        ..rpl_vm::TickInputs::default()
    }
}

/// A VM for `src` with `config`, every extern allowed to be missing.
fn sched_vm(src: &str, config: rpl_vm::Config) -> rpl_vm::Vm {
    let module = rpl_compiler::compile(src, "t").expect("compiles").module;
    let mut l = Linker::new();
    l.allow_missing = true;
    rpl_vm::Vm::new(verify(module).expect("verifies"), l, config).expect("links")
}

/// [`sched_vm`] with the default configuration but for `limits`.
fn sched_vm_with(src: &str, limits: Limits) -> rpl_vm::Vm {
    sched_vm(
        src,
        rpl_vm::Config {
            limits,
            ..rpl_vm::Config::default()
        },
    )
}

/// Hostile-input finding 1: handlers that emit their own event twice
/// doubled the queue every tick (2.1 M events and 299 MB by tick 22, then
/// an out-of-memory abort), because the queue limit counted per run. It is
/// per tick now: the tick's queue never passes the limit, the handler that
/// crosses it faults, and the run goes on.
#[test]
fn event_amplification_is_capped_per_tick() {
    use rpl_vm::TickInputs;
    let src = "@Start; @F; $Keep { loop { wait 1s; } }
        #@Start { join $Keep; emit F; @F { emit F; emit F; } }";
    let limits = Limits {
        queued_events: 64,
        ..Limits::default()
    };
    let mut vm = sched_vm_with(src, limits);
    let m = vm.module().clone();
    let start = m.event("Start").expect("Start");
    let f = m.event("F").expect("F");
    let mut faulted = false;
    let mut dropped = false;
    for tick in 0..40u64 {
        let inputs = TickInputs {
            events: if tick == 0 {
                vec![(start, vec![])]
            } else {
                vec![]
            },
            ..TickInputs::default()
        };
        let r = vm.tick(&inputs).expect("tick");
        let occurrences = r
            .records
            .iter()
            .filter(|x| matches!(&x.body, rpl_vm::sched::trace::Body::Event { event, .. } if *event == f.0))
            .count();
        assert!(
            occurrences <= 64,
            "tick {tick}: {occurrences} occurrences of @F"
        );
        // The @Fault of each handler that found the queue full counts
        // against the same limit: occurrences of every kind stay within it
        // (plus the host's @Start).
        let all = r
            .records
            .iter()
            .filter(|x| matches!(&x.body, rpl_vm::sched::trace::Body::Event { .. }))
            .count();
        assert!(all <= 64 + 1, "tick {tick}: {all} occurrences");
        dropped |= r
            .records
            .iter()
            .any(|x| x.to_json(&m).contains(r#""raised":false"#));
        faulted |= r.records.iter().any(|x| {
            x.to_json(&m)
                .contains("too many events emitted in one tick")
        });
    }
    assert!(faulted, "the handler that crossed the limit faults, traced");
    assert!(
        dropped,
        "faults past the full queue are traced with raised: false"
    );
}

/// Finding 2: bounded code had no cap per tick (1.7·10⁹ instructions in
/// one 10 ms tick from 4 detectors calling a tower of functions). The
/// bounded-code budget caps the tick; the run that crosses it faults, the
/// others and the behaviours go on, and the VM warns when a static bound
/// is over the budget.
#[test]
fn bounded_code_has_a_budget_per_tick() {
    use rpl_vm::{Config, TickInputs};
    let mut src = String::from(
        "sensor s: int; extern fn mark(n: int);\nfn f0(x: int) -> int { return x + 1; }\n",
    );
    for i in 1..5 {
        src += &format!(
            "fn f{i}(x: int) -> int {{ let y = x; {} return y; }}\n",
            (0..10)
                .map(|_| format!("y = f{}(y);", i - 1))
                .collect::<String>()
        );
    }
    for d in 0..4 {
        src += &format!("@D{d} [s] {{ if f4(s) > 0 {{ fire(); }} }}\n#@D{d} {{ mark({d}); }}\n");
    }
    // One detector run's cost, measured under the default budget.
    let mut probe = sched_vm(&src, Config::default());
    let all = probe
        .tick(&TickInputs {
            sensors: vec![(rpl_vm::SensorId(0), Value::Int(1))],
            ..TickInputs::default()
        })
        .expect("tick")
        .stats
        .bounded_instructions;
    let per_run = all / 4;
    let config = Config {
        bounded_budget: per_run * 7 / 2,
        ..Config::default()
    };
    let mut vm = sched_vm(&src, config.clone());
    assert!(vm.warnings().is_empty(), "{:?}", vm.warnings());
    let m = vm.module().clone();
    let r = vm
        .tick(&TickInputs {
            sensors: vec![(rpl_vm::SensorId(0), Value::Int(1))],
            ..TickInputs::default()
        })
        .expect("tick");
    assert!(
        r.stats.bounded_instructions <= config.bounded_budget,
        "{:?}",
        r.stats
    );
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&m)).collect();
    let faults = lines
        .iter()
        .filter(|l| l.contains("bounded-code budget for one tick exhausted"))
        .count();
    // Three detector runs fit and fire; the fourth crosses the budget and
    // faults; the three handlers dispatched after it find nothing left and
    // fault too, each traced, none of them run away.
    assert!(lines[3].contains(r#""behaviour":"@D3""#), "{lines:#?}");
    assert_eq!(faults, 4, "{lines:#?}");
    let fired = lines
        .iter()
        .filter(|l| l.contains(r#""source":"detector""#))
        .count();
    assert_eq!(fired, 3, "{lines:#?}");
    // The next tick has a fresh budget.
    let r = vm.tick(&TickInputs::default()).expect("tick");
    assert_eq!(r.stats.bounded_instructions, 0);
    // A static bound over the budget is warned about when the VM is built.
    let small = Config {
        bounded_budget: per_run / 2,
        ..Config::default()
    };
    let vm = sched_vm(&src, small);
    assert!(
        vm.warnings()
            .iter()
            .any(|w| w.contains("over the bounded-code budget")),
        "{:?}",
        vm.warnings()
    );
}

/// Finding 3: `log` was unmetered (a 512 KiB line in a loop aborted the
/// process). Log output is metered per tick, over every thread, and the
/// line that would cross the limit is never built: its thread faults.
#[test]
fn log_output_is_metered_per_tick() {
    use rpl_vm::TickInputs;
    let src = r#"@Go; var s: string = "0123456789";
        $Big { let t = s; for i in 0..10 { t = t + t; } loop { log(t, t); } }
        $Small { loop { log("ok"); wait 10ms; } }
        #@Go { join $Small; join $Big; }"#;
    let limits = Limits {
        log_bytes: 50_000,
        ..Limits::default()
    };
    let mut vm = sched_vm_with(src, limits);
    let m = vm.module().clone();
    let go = m.event("Go").expect("Go");
    let r = vm.tick(&host_event(go)).expect("tick");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&m)).collect();
    let logged: usize = r
        .records
        .iter()
        .filter_map(|x| match &x.body {
            rpl_vm::sched::trace::Body::Log { text, .. } => Some(text.len()),
            _ => None,
        })
        .sum();
    assert!(logged <= 50_000, "{logged} bytes logged in one tick");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("log output limit for one tick exceeded")),
        "{lines:?}"
    );
    assert_eq!(vm.state(rpl_vm::BehId(0)), rpl_vm::State::Faulted, "$Big");
    // $Small logs on, tick after tick.
    let r = vm.tick(&TickInputs::default()).expect("tick");
    assert!(r
        .records
        .iter()
        .any(|x| matches!(&x.body, rpl_vm::sched::trace::Body::Log { text, .. } if text == "ok")));
}

/// Hostile-input finding 10 (in part): registers a deep call left behind
/// were kept for the thread's life (431 MB over many behaviours), strings
/// in them included. A behaviour that blocks gives them back, and
/// `Vm::memory` reports strings and registers.
#[test]
fn a_deep_call_gives_its_registers_back_when_the_behaviour_blocks() {
    use rpl_vm::Config;
    let src = r#"@Go;
        fn deep(n: int, s: string) -> int {
            if n == 0 { return 0; }
            let t = s + "0123456789";
            return deep(n - 1, t) + 1;
        }
        $B { let d = deep(150, "x"); loop { wait 1h; } }
        #@Go { join $B; }"#;
    let mut vm = sched_vm(src, Config::default());
    let go = vm.module().event("Go").expect("Go");
    vm.tick(&host_event(go)).expect("tick");
    let m = vm.memory();
    assert!(m.registers < 64, "{m:?}");
    // 150 frames held strings of up to 1.5 KB each: all gone.
    assert!(m.string_bytes < 1024, "{m:?}");
}

/// Hostile-input finding 10: one meter holds strings and every thread's
/// registers, the embedder sets it, and a call past it faults its own
/// behaviour only. Many behaviours deep in recursion at once (each
/// preempted mid-call by its slice) used to hold their registers with no
/// limit.
#[test]
fn one_memory_meter_covers_registers_and_strings() {
    use rpl_vm::{Config, TickInputs};
    let src = r#"@Go;
        fn deep(n: int) -> int {
            if n == 0 { return 0; }
            let a = n * 2; let b = a + n; let c = b * a;
            return deep(n - 1) + a + b + c;
        }
        $A { let d = deep(190); log("A done"); }
        $B { let d = deep(190); log("B done"); }
        $C { let d = deep(190); log("C done"); }
        $Small { loop { log("ok"); wait 10ms; } }
        #@Go { join $Small; join $A; join $B; join $C; }"#;
    let run = |memory_bytes: usize| {
        let limits = Limits {
            memory_bytes,
            ..Limits::default()
        };
        let mut vm = sched_vm(
            src,
            Config {
                limits,
                slice: 50,
                ..Config::default()
            },
        );
        let m = vm.module().clone();
        let go = m.event("Go").expect("Go");
        let mut lines = Vec::new();
        let mut peak = 0;
        for t in 0..200 {
            let r = if t == 0 {
                vm.tick(&host_event(go))
            } else {
                vm.tick(&TickInputs::default())
            }
            .expect("tick");
            lines.extend(r.records.iter().map(|x| x.to_json(&m)));
            let mem = vm.memory();
            assert!(mem.charged_bytes <= mem.limit_bytes, "tick {t}: {mem:?}");
            peak = peak.max(mem.charged_bytes);
        }
        (vm, lines, peak)
    };
    // Under the default limit all three finish; their peak together is
    // over 32 KiB of registers.
    let (vm, lines, peak) = run(Limits::default().memory_bytes);
    for b in ["A done", "B done", "C done"] {
        assert!(lines.iter().any(|l| l.contains(b)), "{b} missing");
    }
    assert!(peak > 32 << 10, "peak {peak}");
    assert!(vm.memory().charged_bytes < 4 << 10, "{:?}", vm.memory());
    // Under 32 KiB, some call faults with the memory limit; $Small logs on.
    let (vm, lines, peak) = run(32 << 10);
    assert!(peak <= 32 << 10);
    let faults: Vec<&String> = lines
        .iter()
        .filter(|l| l.contains("memory limit exceeded (registers and strings) in `deep`"))
        .collect();
    assert!(
        !faults.is_empty(),
        "no memory fault in {} lines",
        lines.len()
    );
    let oks = lines.iter().filter(|l| l.contains("\"ok\"")).count();
    assert!(oks >= 199, "$Small ran on: {oks}");
    assert!(
        (0..3).any(|b| vm.state(rpl_vm::BehId(b)) == rpl_vm::State::Faulted),
        "a deep caller faulted"
    );
    // A faulted behaviour gives its registers back.
    assert!(vm.memory().charged_bytes < 4 << 10, "{:?}", vm.memory());
}

/// Issue 12: a host function that panics faults the behaviour that called
/// it, like one that returns an error; the VM and its other behaviours run
/// on, and the same extern can be called again.
#[test]
fn a_panicking_host_function_faults_its_caller_only() {
    use rpl_vm::{Config, Linker, TickInputs, Vm};
    let src = r#"@Go; extern fn flaky(n: int) -> int;
        $Bad { let x = flaky(1); log("not reached"); }
        $Good { loop { let y = flaky(2); log(string(y)); wait 10ms; } }
        #@Go { join $Good; join $Bad; }"#;
    let module = rpl_compiler::compile(src, "p.rpl")
        .expect("compiles")
        .module;
    let program = rpl_vm::verify(module).expect("verifies");
    let mut linker = Linker::new();
    linker.func("flaky", &[Type::Int], Type::Int, |a| match a[0] {
        Value::Int(1) => panic!("sensor bus gone"),
        Value::Int(n) => Ok(Value::Int(n * 10)),
        _ => Err("bad".into()),
    });
    let mut vm = Vm::new(program, linker, Config::default()).expect("links");
    let m = vm.module().clone();
    let go = m.event("Go").expect("Go");
    let r = vm.tick(&host_event(go)).expect("tick");
    let lines: Vec<String> = r.records.iter().map(|x| x.to_json(&m)).collect();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("extern `flaky` failed: panicked: sensor bus gone")),
        "{lines:?}"
    );
    assert_eq!(
        vm.state(m.behaviour("Bad").expect("Bad")),
        rpl_vm::State::Faulted
    );
    for _ in 0..3 {
        vm.tick(&TickInputs::default()).expect("tick");
    }
    assert_eq!(
        vm.state(m.behaviour("Good").expect("Good")),
        rpl_vm::State::Waiting
    );
    vm.check_invariants().expect("consistent after the panic");
}

#[test]
fn format_lowers_to_text_exactly() {
    let src = r#"
        fn f(n: int, t: duration, x: float, ok: bool, s: string) -> string {
            return format("lap {} at {} x={:.2} {:.0} {} {} {{}}", n, t, x, x, ok, s);
        }
        fn empty() -> string { return format(""); }
    "#;
    assert_eq!(
        call(
            src,
            "f",
            &[
                int(3),
                int(5_400_000_000),
                Value::Float(2.675),
                Value::Int(1),
                Value::from("go")
            ]
        ),
        // 2.675 is below the halfway point in binary: 2.67.
        Ok(Some(Value::from("lap 3 at 1h30min x=2.67 3 true go {}")))
    );
    assert_eq!(call(src, "empty", &[]), Ok(Some(Value::from(""))));
}

#[test]
fn pi_is_the_f64_nearest_pi_and_constants_fold() {
    let src = r#"
        const TURN: float = 2.0 * pi;
        fn turn() -> float { return TURN; }
        fn local_pi() -> float { let pi = 3.0; return pi; }
    "#;
    assert_eq!(
        call(src, "turn", &[]),
        Ok(Some(Value::Float(std::f64::consts::TAU)))
    );
    assert_eq!(
        call(src, "local_pi", &[]),
        Ok(Some(Value::Float(3.0))),
        "a local shadows pi"
    );
}

/// Records and lists are charged to the one memory meter while they live:
/// a function that keeps 1,000 records in a list passes a 32 KiB limit and
/// faults there (a fault of the call, not a panic); under the default
/// limit it runs, and when it has returned everything it made is given
/// back.
#[test]
fn records_and_lists_are_charged_to_the_memory_meter() {
    let src = "type P = { a: int, b: int };
        fn keep() -> int {
            let xs: [P; 1000] = [];
            for i in 0..1000 { xs.push(P { a: i, b: i }); }
            return xs.len();
        }";
    let program = verify(
        rpl_compiler::compile(src, "m.rpl")
            .expect("compiles")
            .module,
    )
    .expect("verifies");
    let small = Limits {
        memory_bytes: 32 * 1024,
        ..Limits::default()
    };
    let mut vm = Instance::new(program.clone(), Linker::new(), small).expect("links");
    match vm.call("keep", &[]) {
        Err(CallError::Fault(f)) => assert_eq!(f.kind, FaultKind::MemoryLimit, "{f}"),
        other => panic!("{other:?}"),
    }
    let mut vm = Instance::new(program, Linker::new(), Limits::default()).expect("links");
    assert_eq!(vm.call("keep", &[]), Ok(Some(int(1000))));
    // Through the scheduler: after the behaviour, the meter holds what it
    // holds after one that makes no aggregates.
    let charged = |body: &str| {
        let src2 = format!("{src} var n: int = 0; @Go; $K {{ {body} }} #@Go {{ join $K; }}");
        let program = verify(
            rpl_compiler::compile(&src2, "m.rpl")
                .expect("compiles")
                .module,
        )
        .expect("verifies");
        let mut vm =
            rpl_vm::Vm::new(program, Linker::new(), rpl_vm::Config::default()).expect("links");
        let go = vm.event("Go").expect("event");
        let mut i = rpl_vm::TickInputs::default();
        i.emit(go, vec![]);
        vm.tick(&i).expect("tick");
        vm.tick(&rpl_vm::TickInputs::default()).expect("tick");
        assert_eq!(vm.global(rpl_vm::GlobalId(0)), Some(&int(1000)));
        vm.memory().charged_bytes
    };
    assert_eq!(
        charged("n = keep();"),
        charged("n = 1000;"),
        "every record and the list were given back"
    );
}
