//! `call within d [else v]`: an async call with a deadline. The deadline
//! cancels the call (the host hears of it in `cancelled`) and the behaviour
//! goes on knowing which happened; a completion in time wins; the deadline's
//! clock stops while the behaviour is held, as a `wait`'s does.

use rpl_bytecode::Value;
use rpl_vm::{Config, Linker, TickInputs, Vm};

const SRC: &str = "
    extern async fn walk_to(x: float) -> bool;
    var result: int = 0;
    @Go; @Hold; @Free;
    $Walk { let ok = walk_to(1.0) within 50ms else false; if ok { result = 1; } else { result = 2; } }
    #@Go { join $Walk; @Hold { suspend $Walk; } @Free { resume $Walk; } }
";

fn vm() -> Vm {
    vm_of(SRC)
}

fn emit(vm: &mut Vm, name: &str) -> TickInputs {
    let e = vm.event(name).expect("event");
    let mut i = TickInputs::default();
    i.emit(e, vec![]);
    i
}

fn result(vm: &Vm) -> Value {
    vm.global(rpl_vm::GlobalId(0)).cloned().expect("global")
}

#[test]
fn the_deadline_cancels_the_call_and_says_so() {
    let mut vm = vm();
    let module = vm.module().clone();
    let go = emit(&mut vm, "Go");
    let r = vm.tick(&go).expect("tick");
    let ticket = r.async_calls[0].ticket;
    // 50 ms at 10 ms a tick: five ticks later the call is cancelled.
    for n in 1..=5 {
        let r = vm.tick(&TickInputs::default()).expect("tick");
        let cancelled = r.cancelled.to_vec();
        if n < 5 {
            assert!(cancelled.is_empty(), "tick {n}");
        } else {
            assert_eq!(cancelled, [ticket], "the host is told to abandon it");
            assert!(r
                .records
                .iter()
                .any(|x| x.to_json(&module).contains("\"timed out\"")));
        }
    }
    assert_eq!(result(&vm), Value::Int(2), "it went on with `else false`");
    // A completion after the deadline is late: ignored.
    let mut late = TickInputs::default();
    late.complete(ticket, Ok(Value::Int(1)));
    vm.tick(&late).expect("a late completion is not an error");
    assert_eq!(result(&vm), Value::Int(2));
}

#[test]
fn a_completion_in_time_wins() {
    let mut vm = vm();
    let go = emit(&mut vm, "Go");
    let ticket = vm.tick(&go).expect("tick").async_calls[0].ticket;
    vm.tick(&TickInputs::default()).expect("tick");
    let mut done = TickInputs::default();
    done.complete(ticket, Ok(Value::Int(1)));
    vm.tick(&done).expect("tick");
    assert_eq!(result(&vm), Value::Int(1));
    for _ in 0..10 {
        assert!(vm
            .tick(&TickInputs::default())
            .expect("tick")
            .cancelled
            .is_empty());
    }
}

#[test]
fn the_deadline_stops_while_the_behaviour_is_suspended() {
    let mut vm = vm();
    let go = emit(&mut vm, "Go");
    let ticket = vm.tick(&go).expect("tick").async_calls[0].ticket;
    vm.tick(&TickInputs::default()).expect("tick"); // 10 ms of 50 gone
    let hold = emit(&mut vm, "Hold");
    assert_eq!(vm.tick(&hold).expect("tick").paused, [ticket]);
    for _ in 0..20 {
        assert!(vm
            .tick(&TickInputs::default())
            .expect("tick")
            .cancelled
            .is_empty());
    }
    let free = emit(&mut vm, "Free");
    assert_eq!(vm.tick(&free).expect("tick").resumed, [ticket]);
    // 20 ms were used before the hold (the call's tick and one more); 30
    // are left after it.
    let mut at = 0;
    for n in 1..=10 {
        if !vm
            .tick(&TickInputs::default())
            .expect("tick")
            .cancelled
            .is_empty()
        {
            at = n;
            break;
        }
    }
    assert_eq!(at, 3, "cancelled 30 ms after the resume");
    assert_eq!(result(&vm), Value::Int(2));
}

/// A VM of `src`, `walk_to` and `count` async, 10 ms ticks, invariants on.
fn vm_of(src: &str) -> Vm {
    let program = rpl_vm::verify(
        rpl_compiler::compile(src, "d.rpl")
            .expect("compiles")
            .module,
    )
    .expect("verifies");
    let mut l = Linker::new();
    l.async_func(
        "walk_to",
        &[rpl_bytecode::Type::Float],
        rpl_bytecode::Type::Bool,
    );
    l.async_func("count", &[], rpl_bytecode::Type::Int);
    let mut vm = Vm::new(program, l, Config::default()).expect("links");
    vm.set_invariant_checks(true);
    vm
}

/// The tick, counted from the call's, at which the host is told to
/// abandon `ticket` (at most `n` ticks on).
fn cancelled_after(vm: &mut Vm, ticket: u64, n: u32) -> Option<u32> {
    (1..=n).find(|_| {
        vm.tick(&TickInputs::default())
            .expect("tick")
            .cancelled
            .contains(&ticket)
    })
}

/// Issue 33: a deadline that is not a whole number of ticks rounds up, as
/// `wait` does: `within 55ms` at 10 ms ticks cancels six ticks on, not
/// five.
#[test]
fn a_deadline_between_ticks_rounds_up() {
    let mut vm = vm_of(&SRC.replace("within 50ms", "within 55ms"));
    let go = emit(&mut vm, "Go");
    let ticket = vm.tick(&go).expect("tick").async_calls[0].ticket;
    assert_eq!(cancelled_after(&mut vm, ticket, 10), Some(6));
}

/// Issue 33: a call that times out takes the `else` value, not the result
/// type's zero: `count() within 55ms else 99` gives 99.
#[test]
fn a_timed_out_call_takes_its_else_value() {
    let mut vm = vm_of(
        "extern async fn count() -> int; var result: int = 0; @Go;
         $C { result = count() within 55ms else 99; }
         #@Go { join $C; }",
    );
    let go = emit(&mut vm, "Go");
    let ticket = vm.tick(&go).expect("tick").async_calls[0].ticket;
    assert_eq!(cancelled_after(&mut vm, ticket, 10), Some(6));
    vm.tick(&TickInputs::default()).expect("tick");
    assert_eq!(result(&vm), Value::Int(99));
}

/// Issue 33: a behaviour that ends while a `within` deadline runs leaves no
/// deadline behind: joined again, its new call runs its own full deadline,
/// not the rest of the old one.
#[test]
fn an_ended_behaviour_leaves_no_deadline_behind() {
    let mut vm = vm_of(
        "extern async fn walk_to(x: float) -> bool; @Go; @Stop;
         $Walk { let ok = walk_to(1.0) within 100ms else false; }
         #@Go { join $Walk; } #@Stop { quit $Walk; }",
    );
    let go = emit(&mut vm, "Go");
    vm.tick(&go).expect("tick"); // the first call, due to time out 10 on
    vm.tick(&TickInputs::default()).expect("tick");
    let stop = emit(&mut vm, "Stop");
    vm.tick(&stop).expect("tick"); // quit 2 ticks in
    let go = emit(&mut vm, "Go");
    let r = vm.tick(&go).expect("tick"); // joined anew 3 ticks in
    let ticket = r.async_calls[0].ticket;
    // The old deadline would fire 7 ticks on; the new one is 10 on.
    assert_eq!(cancelled_after(&mut vm, ticket, 15), Some(10));
}

/// Issue 33: `wait until c or d` and `call within d` follow one rule: their
/// deadlines count only the time the behaviour is active. Held for 200 ms
/// after 20 ms, both give up 80 ms after the resume, not at once.
#[test]
fn both_deadline_forms_count_only_active_time() {
    let src = "extern async fn walk_to(x: float) -> bool; var never: bool = false;
        var done_wait: int = 0; var done_call: int = 0;
        @Go; @Hold; @Free;
        $A { wait until never or 100ms; done_wait = tick(); }
        $B { let ok = walk_to(1.0) within 100ms else false; done_call = tick(); }
        #@Go { join $A; join $B; @Hold { suspend $A; suspend $B; } @Free { resume $A; resume $B; } }";
    let mut vm = vm_of(src);
    let go = emit(&mut vm, "Go");
    vm.tick(&go).expect("tick"); // tick 0: both start
    vm.tick(&TickInputs::default()).expect("tick"); // tick 1
    let hold = emit(&mut vm, "Hold");
    vm.tick(&hold).expect("tick"); // tick 2: held
    for _ in 0..20 {
        vm.tick(&TickInputs::default()).expect("tick");
    }
    let free = emit(&mut vm, "Free");
    vm.tick(&free).expect("tick"); // tick 23: resumed
    for _ in 0..20 {
        vm.tick(&TickInputs::default()).expect("tick");
    }
    let at = |name: &str| {
        let g = vm
            .module()
            .globals
            .iter()
            .position(|g| g.name == name)
            .unwrap();
        match vm.global(rpl_vm::GlobalId(g as u32)) {
            Some(Value::Int(t)) => *t,
            other => panic!("{other:?}"),
        }
    };
    let (w, c) = (at("done_wait"), at("done_call"));
    assert!(
        w > 23 && c > 23,
        "neither gave up during the hold: wait {w}, call {c}"
    );
    assert!((w - c).abs() <= 1, "one rule for both: wait {w}, call {c}");
}
