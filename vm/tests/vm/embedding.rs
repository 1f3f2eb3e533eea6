//! The typed embedding API: host functions whose signature comes from the
//! closure, a host context, handles resolved once, and every misuse an
//! error rather than a panic.

use crate::common::tick_lines;
use core::time::Duration;
use rpl_vm::{Config, HostError, LinkError, Linker, State, TickInputs, Vm};

fn program(src: &str) -> rpl_vm::Verified {
    rpl_vm::verify(
        rpl_compiler::compile(src, "e.rpl")
            .expect("compiles")
            .module,
    )
    .expect("verifies")
}

#[derive(Default)]
struct Robot {
    speed: f64,
    said: Vec<String>,
    waited: Duration,
}

const SRC: &str = "sensor battery: float; sensor door: bool; @Go (n: int);
    extern fn drive(v: float) -> bool; extern fn say(s: string, n: int);
    extern fn pause(d: duration); extern fn limit() -> float;
    $Run(n: int) { let ok = drive(limit()); say(\"lap\", n); pause(250ms); }
    #@Go(n) { join $Run(n); }";

fn linker() -> Linker {
    let mut l = Linker::new();
    l.context(Robot::default())
        .func_wrap("drive", |r: &mut Robot, v: f64| {
            r.speed = v;
            v > 0.0
        })
        .func_wrap("say", |r: &mut Robot, s: String, n: i64| {
            r.said.push(format!("{s} {n}"))
        })
        .func_wrap("pause", |r: &mut Robot, d: Duration| r.waited += d)
        .func_wrap("limit", || 0.8);
    l
}

#[test]
fn typed_host_functions_get_the_context_and_their_arguments() {
    let mut vm = Vm::new(program(SRC), linker(), Config::default()).expect("links");
    let go = vm.event("Go").expect("Go");
    let run = vm.behaviour("Run").expect("Run");
    vm.tick(TickInputs::default().emit(go, vec![rpl_bytecode::Value::Int(3)]))
        .expect("tick");
    assert_eq!(vm.state_of(run), State::Finished);
    let r = vm.context::<Robot>().expect("a Robot");
    assert_eq!(r.speed, 0.8);
    assert_eq!(r.said, ["lap 3"]);
    assert_eq!(r.waited, Duration::from_millis(250));
    vm.context_mut::<Robot>().expect("a Robot").speed = 0.0;
    assert_eq!(vm.context::<Robot>().map(|r| r.speed), Some(0.0));
    assert!(
        vm.context::<String>().is_none(),
        "another type is not there"
    );
}

#[test]
fn sensor_handles_are_typed_and_checked_once() {
    let mut vm = Vm::new(program(SRC), linker(), Config::default()).expect("links");
    let battery = vm.sensor::<f64>("battery").expect("battery");
    let door = vm.sensor::<bool>("door").expect("door");
    vm.tick(TickInputs::default().set(battery, 0.5).set(door, true))
        .expect("tick");
    assert_eq!(vm.read(battery), Some(0.5));
    assert_eq!(vm.read(door), Some(true));
    assert_eq!(
        vm.sensor::<i64>("battery").err(),
        Some(HostError::HandleType {
            kind: "sensor",
            name: "battery".into(),
            declared: "float".into(),
            asked: "a float, not a int".into(),
        })
    );
    let e = vm.sensor::<f64>("batery").expect_err("unknown");
    assert_eq!(e.to_string(), "the program has no sensor `batery`");
    assert!(vm.event("Stop").is_err() && vm.behaviour("Walk").is_err());
}

#[test]
fn a_closure_whose_types_differ_from_the_program_does_not_link() {
    let mut l = linker();
    l.func_wrap("drive", |v: i64| v > 0);
    match Vm::new(program(SRC), l, Config::default()) {
        Err(LinkError::Signature { name, module, host }) => {
            assert_eq!(name, "drive");
            assert_eq!(module, "fn(float) -> bool");
            assert_eq!(host, "fn(int) -> bool");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("linked"),
    }
    // A context function with no context, or another one.
    let mut l = Linker::new();
    l.allow_missing = true;
    l.func_wrap("drive", |r: &mut Robot, v: f64| {
        r.speed = v;
        true
    });
    match Vm::new(program(SRC), l, Config::default()) {
        Err(LinkError::Context { name, needs, has }) => {
            assert_eq!(name, "drive");
            assert!(needs.ends_with("Robot"), "{needs}");
            assert_eq!(has, "()");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("linked"),
    }
}

#[test]
fn an_error_result_faults_the_caller_with_its_message() {
    let src = "extern fn check(n: int) -> int; @Go; $B { let x = check(-1); } #@Go { join $B; }";
    let mut l = Linker::new();
    l.func_wrap("check", |n: i64| {
        if n < 0 {
            Err(format!("{n} is negative"))
        } else {
            Ok(n)
        }
    });
    let mut vm = Vm::new(program(src), l, Config::default()).expect("links");
    let go = vm.event("Go").expect("Go");
    let faults: Vec<String> = tick_lines(&mut vm, TickInputs::default().emit(go, vec![]))
        .into_iter()
        .filter(|j| j.contains("\"kind\":\"fault\""))
        .collect();
    assert_eq!(faults.len(), 1);
    assert!(
        faults[0].contains("extern `check` failed: -1 is negative"),
        "{faults:?}"
    );
}

#[test]
fn a_negative_duration_argument_is_a_fault_not_a_wrap() {
    let src = "extern fn pause(d: duration); @Go; $B { pause(0s - 5ms); } #@Go { join $B; }";
    let mut l = Linker::new();
    l.func_wrap("pause", |_d: Duration| ());
    let mut vm = Vm::new(program(src), l, Config::default()).expect("links");
    let go = vm.event("Go").expect("Go");
    let lines = tick_lines(&mut vm, TickInputs::default().emit(go, vec![]));
    assert!(lines
        .iter()
        .any(|j| j.contains("argument 1 has the wrong type")));
}

#[test]
fn uncaught_panics_unwind_to_the_host() {
    let src = "extern fn boom(); @Go; $B { boom(); } #@Go { join $B; }";
    let mut l = Linker::new();
    l.uncaught_panics()
        .func_wrap("boom", || -> () { panic!("driver bug") });
    let mut vm = Vm::new(program(src), l, Config::default()).expect("links");
    let go = vm.event("Go").expect("Go");
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        vm.tick(TickInputs::default().emit(go, vec![])).map(|_| ())
    }));
    assert!(r.is_err(), "the panic reached the host");
}

/// A host builds records and lists as values (`Value::record`,
/// `Value::list`), checked against the program's type table; one of the
/// wrong shape is refused, not run.
#[test]
fn the_host_builds_and_reads_records_and_lists() {
    use rpl_bytecode::Value;
    let src = "type P = { x: float, y: float }; sensor at_: P;
        extern fn route() -> [P; 2];
        var last: P = P { x: 0.0, y: 0.0 };
        var got: [P; 2] = [];
        @Moved [at_] { when at_.x > 1.0 { fire(); } }
        #@Moved { last = at_; got = route(); }";
    let mut l = Linker::new();
    l.func("route", &[], rpl_bytecode::Type::List(1), |_| {
        Ok(Value::list(
            vec![Value::record(vec![Value::Float(1.0), Value::Float(2.0)])],
            2,
        ))
    });
    let mut vm = Vm::new(program(src), l, Config::default()).expect("links");
    let at = vm
        .module()
        .sensors
        .iter()
        .position(|s| s.name == "at_")
        .unwrap() as u32;
    let p = Value::record(vec![Value::Float(3.0), Value::Float(4.0)]);
    vm.tick(TickInputs::default().push(rpl_vm::Input::Sensor(rpl_vm::SensorId(at), p.clone())))
        .expect("tick");
    let g = |vm: &Vm, name: &str| {
        let m = vm.module();
        let i = m.globals.iter().position(|g| g.name == name).unwrap();
        vm.global(rpl_vm::GlobalId(i as u32)).cloned()
    };
    assert_eq!(g(&vm, "last"), Some(p));
    let route = g(&vm, "got").expect("a global");
    let first = &route.items().expect("a list")[0];
    assert_eq!(first.items().expect("a record")[1], Value::Float(2.0));
    // Three fields where the record has two: refused before the tick.
    let bad = Value::record(vec![Value::Float(1.0); 3]);
    assert!(matches!(
        vm.tick(TickInputs::default().push(rpl_vm::Input::Sensor(rpl_vm::SensorId(at), bad))),
        Err(HostError::SensorType { .. })
    ));
}

/// Each limit name sets its own field, and only it; an unknown name sets
/// nothing.
#[test]
fn each_limit_name_sets_its_own_field() {
    use rpl_vm::Config;
    let fields = |c: &Config| {
        [
            c.limits.threads as u64,
            c.budget,
            c.slice,
            c.limits.string_bytes as u64,
            c.limits.queued_events as u64,
            c.bounded_budget,
            c.limits.log_bytes as u64,
            c.limits.memory_bytes as u64,
        ]
    };
    for (i, key) in Config::LIMIT_KEYS.iter().enumerate() {
        let mut c = Config::default();
        let before = fields(&c);
        assert!(c.set_limit(key, 4242), "{key}");
        let after = fields(&c);
        for (j, (b, a)) in before.iter().zip(after).enumerate() {
            if i == j {
                assert_eq!(a, 4242, "{key} sets field {j}");
            } else {
                assert_eq!(*b, a, "{key} leaves field {j} alone");
            }
        }
    }
    let mut c = Config::default();
    assert!(!c.set_limit("stack", 1));
    assert_eq!(c, Config::default());
}

/// A typed async extern: its handle tells its calls apart from other
/// externs' and reads their arguments; its signature is checked at link.
#[test]
fn an_async_handle_matches_its_calls_and_its_signature_is_checked() {
    use rpl_vm::{verify, Config, LinkError, Linker, TickInputs, Vm};
    let src = "extern async fn walk_to(x: float, y: float) -> bool;
        extern async fn say(text: string) -> bool; @Go;
        var arrived: int = 0; var said: bool = false;
        $Walk { if walk_to(1.5, -2.0) { arrived += 1; } }
        $Talk { said = say(\"hi\"); }
        #@Go { join $Walk; join $Talk; }";
    let program = || {
        verify(
            rpl_compiler::compile(src, "w.rpl")
                .expect("compiles")
                .module,
        )
        .expect("verifies")
    };
    let mut l = Linker::new();
    let walk_to = l.async_wrap::<(f64, f64), bool>("walk_to");
    let say = l.async_wrap::<(String,), bool>("say");
    assert_eq!(walk_to.id(), None, "not linked yet");
    let mut vm = Vm::new(program(), l, Config::default()).expect("links");
    assert_eq!(walk_to.id().map(|x| x.0), Some(0));
    assert_eq!(walk_to.name(), "walk_to");
    let go = vm.event("Go").expect("Go");
    let calls = vm
        .tick(TickInputs::default().emit(go, vec![]))
        .expect("tick")
        .async_calls
        .to_vec();
    assert_eq!(calls.len(), 2);
    let (w, s) = if walk_to.args(&calls[0]).is_some() {
        (&calls[0], &calls[1])
    } else {
        (&calls[1], &calls[0])
    };
    assert_eq!(walk_to.args(w), Some((1.5, -2.0)));
    assert_eq!(walk_to.args(s), None, "another extern's call");
    assert_eq!(say.args(s), Some(("hi".to_owned(),)));
    let mut done = TickInputs::default();
    walk_to.complete(&mut done, w.ticket, true);
    say.complete(&mut done, s.ticket, false);
    vm.tick(&done).expect("completions");
    assert_eq!(vm.global_value::<i64>("arrived"), Ok(1));
    assert_eq!(vm.global_value::<bool>("said"), Ok(false));
    // A Rust signature that is not the program's is a link error.
    let mut l = Linker::new();
    let _ = l.async_wrap::<(i64, f64), bool>("walk_to");
    l.allow_missing = true;
    match Vm::new(program(), l, Config::default()) {
        Err(LinkError::Signature { name, .. }) => assert_eq!(name, "walk_to"),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("an (int, float) walk_to linked against (float, float)"),
    }
}

/// Globals by name or by typed handle; a wrong Rust type is refused in
/// RPL's names.
#[test]
fn globals_are_read_by_name_or_typed_handle() {
    use rpl_vm::{verify, Config, HostError, Linker, TickInputs, Vm};
    let src = "var laps: int = 0; var ratio: float = 0.5; var mode: string = \"idle\";
        @T every 10ms; #@T { laps += 1; mode = \"busy\"; }";
    let module = rpl_compiler::compile(src, "g.rpl")
        .expect("compiles")
        .module;
    let mut vm = Vm::new(
        verify(module).expect("verifies"),
        Linker::new(),
        Config::default(),
    )
    .expect("links");
    let laps = vm.global_handle::<i64>("laps").expect("laps");
    assert_eq!(vm.get(laps), Some(0));
    for _ in 0..3 {
        vm.tick(&TickInputs::default()).expect("tick");
    }
    let after3 = vm.get(laps).expect("an int");
    assert!(after3 >= 2, "{after3}");
    vm.tick(&TickInputs::default()).expect("tick");
    assert_eq!(vm.get(laps), Some(after3 + 1), "one lap a tick");
    assert_eq!(vm.global_value::<f64>("ratio"), Ok(0.5));
    assert_eq!(vm.global_value::<String>("mode"), Ok("busy".to_owned()));
    let e = vm.global_handle::<f64>("laps").expect_err("an int");
    assert_eq!(e.to_string(), "global `laps` is a int: a int, not a float");
    assert!(matches!(
        vm.global_value::<i64>("lap"),
        Err(HostError::UnknownName { kind: "global", .. })
    ));
}

rpl_vm::record! {
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Point { x: f64, y: f64 }
}
rpl_vm::record! {
    #[derive(Clone, Debug, PartialEq)]
    struct Goal { name: String, pos: Point, urgent: bool }
}
rpl_vm::record! {
    #[derive(Debug)]
    struct Swapped { y: f64, x: f64 }
}
rpl_vm::record! {
    #[derive(Debug)]
    struct Flat { x: i64, y: i64 }
}

const RECORDS: &str = "type Point = { x: float, y: float };
    type Goal = { name: string, pos: Point, urgent: bool };
    sensor goal: Goal;
    extern fn nearest(p: Point) -> Point;
    extern async fn go(g: Goal) -> bool;
    var seen: Point = Point { x: 0.0, y: 0.0 };
    var reached: int = 0;
    @Go;
    $Walk { seen = nearest(goal.pos); if go(goal) { reached += 1; } }
    #@Go { join $Walk; }";

/// Rust structs stand for RPL records by name and field: as sensors,
/// sync extern arguments and results, async arguments, and globals, with
/// records inside records; a struct that differs does not link, and says
/// where.
#[test]
fn records_cross_as_rust_structs_matched_by_field_name() {
    let mut l = Linker::new();
    l.func_wrap("nearest", |p: Point| Point {
        x: p.x.round(),
        y: p.y.round(),
    });
    let go = l.async_wrap::<(Goal,), bool>("go");
    let mut vm = Vm::new(program(RECORDS), l, Config::default()).expect("links");
    let goal = vm.sensor::<Goal>("goal").expect("a Goal");
    let want = Goal {
        name: "dock".into(),
        pos: Point { x: 1.4, y: 2.6 },
        urgent: true,
    };
    let start = vm.event("Go").expect("Go");
    let mut inputs = TickInputs::default();
    inputs.set(goal, want.clone()).emit(start, vec![]);
    let calls = vm.tick(&inputs).expect("tick").async_calls.to_vec();
    assert_eq!(vm.read(goal), Some(want.clone()));
    let seen = vm.global_handle::<Point>("seen").expect("a Point");
    assert_eq!(vm.get(seen), Some(Point { x: 1.0, y: 3.0 }));
    assert_eq!(go.args(&calls[0]), Some((want,)));
    let mut done = TickInputs::default();
    go.complete(&mut done, calls[0].ticket, true);
    vm.tick(&done).expect("tick");
    assert_eq!(vm.global_value::<i64>("reached"), Ok(1));

    // Another field order, other field types, another record: refused,
    // each in RPL's terms.
    let e = vm.sensor::<Swapped>("goal").expect_err("not a Goal");
    assert!(
        e.to_string()
            .contains("the record is `Goal`, not `Swapped`"),
        "{e}"
    );
    let e = vm.global_handle::<Point>("reached").expect_err("an int");
    assert!(e.to_string().contains("a int, not a record"), "{e}");
    let link = |f: fn(&mut Linker)| {
        let mut l = Linker::new();
        l.allow_missing = true;
        f(&mut l);
        match Vm::new(program(RECORDS), l, Config::default()) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("linked"),
        }
    };
    let e = link(|l| {
        l.func_wrap("nearest", |p: Flat| p);
    });
    assert!(
        e.contains("fn(Point) -> Point") && e.contains("fn(Flat) -> Flat"),
        "{e}"
    );
    rpl_vm::record! { struct Point2 { y: f64, x: f64 } }
    let _ = Point2 { y: 0.0, x: 0.0 };
    let e = program_with_point(|l| {
        l.func_wrap("nearest", |p: Point2| p);
    });
    assert!(
        e.contains("field 1 of `Point2` is `x` in RPL and `y` in Rust"),
        "{e}"
    );
}

/// Links `RECORDS` with its `Point` renamed to `Point2`, so that a struct
/// named `Point2` with other fields reaches the field check.
fn program_with_point(f: fn(&mut Linker)) -> String {
    let src = RECORDS.replace("Point", "Point2");
    let mut l = Linker::new();
    l.allow_missing = true;
    f(&mut l);
    match Vm::new(program(&src), l, Config::default()) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("linked"),
    }
}
