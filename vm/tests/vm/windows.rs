//! Register windows (`interp::window`): a thread runs with a window of 16,
//! 64 or 256 registers, the widest that its calls can reach. These check
//! that functions of every width give the same results across calls
//! between widths, when stopped and resumed after any instruction, and
//! that only the registers in use are charged to the memory meter.

use rpl_bytecode::Value;
use rpl_vm::{FaultKind, Instance, Limits, Linker, Outcome, Thread};

/// A function of `n` locals, each used once at the end, so that each
/// needs its own register: `sum_{i<n} (a + i)`.
fn wide(name: &str, n: usize) -> String {
    let mut s = format!("fn {name}(a: int) -> int {{\n");
    for i in 0..n {
        s += &format!("    let v{i} = a + {i};\n");
    }
    s += "    return 0";
    for i in 0..n {
        s += &format!(" + v{i}");
    }
    s + ";\n}\n"
}

fn source() -> String {
    // `small` (a few registers) calls `mid` (17..=64) and `big` (> 64),
    // and recurses, so that returns cross widths both ways.
    wide("mid", 30)
        + &wide("big", 90)
        + "fn small(n: int) -> int { if n == 0 { return 0; } return mid(n) + big(n) + small(n - 1); }\n"
}

fn expected(n: i64) -> i64 {
    let w = |a: i64, k: i64| (0..k).map(|i| a + i).sum::<i64>();
    (1..=n).map(|a| w(a, 30) + w(a, 90)).sum()
}

fn instance(limits: Limits) -> Instance {
    let module = rpl_compiler::compile(&source(), "w.rpl")
        .expect("compiles")
        .module;
    let program = rpl_vm::verify(module).expect("verifies");
    Instance::new(program, Linker::new(), limits).expect("links")
}

fn regs(inst: &Instance, name: &str) -> u16 {
    let m = inst.program().module();
    m.funcs[m.func(name).expect("declared").ix()].regs
}

#[test]
fn the_program_has_functions_of_every_width() {
    let inst = instance(Limits::default());
    assert!(regs(&inst, "small") <= 16);
    assert!(
        (17..=64).contains(&regs(&inst, "mid")),
        "{}",
        regs(&inst, "mid")
    );
    assert!(regs(&inst, "big") > 64, "{}", regs(&inst, "big"));
}

#[test]
fn calls_across_widths_give_the_same_results() {
    let mut inst = instance(Limits::default());
    for n in [0, 1, 2, 7] {
        assert_eq!(
            inst.call("small", &[Value::Int(n)]).expect("runs"),
            Some(Value::Int(expected(n)))
        );
        // Each width on its own, too.
        assert_eq!(
            inst.call("mid", &[Value::Int(n)]).expect("runs"),
            Some(Value::Int((0..30).map(|i| n + i).sum()))
        );
    }
}

#[test]
fn stopping_after_any_instruction_changes_nothing() {
    let mut inst = instance(Limits::default());
    let f = inst.program().module().func("small").expect("declared");
    let mut straight = Thread::new(inst.program(), f.0, &[Value::Int(3)]).expect("args");
    let mut fuel = u64::MAX;
    let Outcome::Finished(Some(want)) = inst.run(&mut straight, &mut fuel) else {
        panic!("runs to the end");
    };
    let used = u64::MAX - fuel;
    assert_eq!(want, Value::Int(expected(3)));
    for slice in [1, 2, 3, 7, 64] {
        let mut t = Thread::new(inst.program(), f.0, &[Value::Int(3)]).expect("args");
        let mut spent = 0;
        let got = loop {
            let mut fuel = slice;
            let o = inst.run(&mut t, &mut fuel);
            spent += slice - fuel;
            match o {
                Outcome::OutOfFuel => assert_eq!(fuel, 0),
                Outcome::Finished(v) => break v,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(got, Some(want.clone()), "slices of {slice}");
        assert_eq!(spent, used, "slices of {slice}");
    }
}

#[test]
fn only_the_registers_in_use_are_charged() {
    let mut inst = instance(Limits::default());
    let m = inst.program().module();
    let (small, big) = (m.func("small").unwrap(), m.func("big").unwrap());
    // A thread in `small`, which reaches `big`, runs with a window of 256:
    // stopped inside `big`, it holds the registers of both frames, not
    // the window.
    let mut t = Thread::new(inst.program(), small.0, &[Value::Int(1)]).expect("args");
    assert_eq!(t.registers(), usize::from(regs(&inst, "small")).max(1));
    let mut fuel = 40;
    assert_eq!(inst.run(&mut t, &mut fuel), Outcome::OutOfFuel);
    assert_eq!(t.depth(), 2, "stopped in a callee");
    assert!(t.registers() < usize::from(regs(&inst, "small") + regs(&inst, "big")) + 16);
    assert!(t.registers() < 256, "{}", t.registers());
    // `big` alone: its own registers.
    let t = Thread::new(inst.program(), big.0, &[Value::Int(1)]).expect("args");
    assert_eq!(t.registers(), usize::from(regs(&inst, "big")));
}

#[test]
fn the_memory_limit_counts_registers_in_use_not_the_window() {
    // Enough memory for `small`'s registers and a little more, not for
    // `big`'s: the call into `big` faults; a run of `mid` alone, whose
    // window is also wider than its registers, fits.
    let bytes = rpl_bytecode::REGISTER_BYTES;
    let m = instance(Limits::default());
    let (s, mid, big) = (regs(&m, "small"), regs(&m, "mid"), regs(&m, "big"));
    let limit = (usize::from(s) + usize::from(mid) + 8) * bytes;
    assert!(limit < (usize::from(s) + usize::from(big)) * bytes);
    assert!(limit > 64 * bytes / 2);
    let limits = Limits {
        memory_bytes: limit,
        ..Limits::default()
    };
    let mut inst = instance(limits);
    let err = inst.call("small", &[Value::Int(1)]).expect_err("too big");
    match err {
        rpl_vm::CallError::Fault(f) => assert_eq!(f.kind, FaultKind::MemoryLimit),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        inst.call("mid", &[Value::Int(2)]).expect("fits"),
        Some(Value::Int((0..30).map(|i| 2 + i).sum()))
    );
}
