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
    let program = rpl_vm::verify(
        rpl_compiler::compile(SRC, "d.rpl")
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
    let config = Config {
        period_us: 10_000,
        ..Config::default()
    };
    let mut vm = Vm::new(program, l, config).expect("links");
    vm.set_invariant_checks(true);
    vm
}

fn emit(vm: &mut Vm, name: &str) -> TickInputs {
    let e = vm.event(name).expect("event");
    let mut i = TickInputs::default();
    i.emit(e, vec![]);
    i
}

fn result(vm: &Vm) -> Value {
    vm.global(0).cloned().expect("global")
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
