//! A loop's pool constants live in registers loaded before it
//! (`compiler/src/codegen/hoist.rs`): the loop reads them there, computes
//! what it computed with a `LoadK` a pass, and a body that fits the 256
//! registers only without them still compiles.

use rpl_bytecode::instr::Instr;
use rpl_bytecode::Value;
use rpl_vm::{verify, Instance, Limits, Linker, Outcome, Thread};

fn compile(src: &str) -> rpl_vm::Verified {
    let module = rpl_compiler::compile(src, "hoist.rpl")
        .unwrap_or_else(|d| panic!("{src}\n{d:?}"))
        .module;
    verify(module).expect("verifies")
}

fn call(p: &rpl_vm::Verified, name: &str, args: &[Value]) -> Value {
    let mut vm = Instance::new(p.clone(), Linker::new(), Limits::default()).expect("links");
    let f = p.module().func(name).expect("the function");
    let mut t = Thread::new(p, f.0, args).expect("thread");
    let mut fuel = u64::MAX;
    match vm.run(&mut t, &mut fuel) {
        Outcome::Finished(Some(v)) => v,
        other => panic!("{name}: {other:?}"),
    }
}

/// The `LoadK`s of `name` inside its loop: between the first backward
/// jump's target and that jump.
fn loads_in_loop(p: &rpl_vm::Verified, name: &str) -> (usize, usize) {
    let code = &p.module().funcs[p.module().func(name).expect("fn").ix()].code;
    let (back, top) = code
        .iter()
        .enumerate()
        .find_map(|(pc, i)| {
            let off = i.jump_offset()?;
            (off < 0).then(|| (pc, (pc as i64 + 1 + off as i64) as usize))
        })
        .expect("a loop");
    let is_load = |i: &&Instr| matches!(i, Instr::LoadK { .. });
    let inside = code[top..=back].iter().filter(is_load).count();
    let before = code[..top].iter().filter(is_load).count();
    (before, inside)
}

#[test]
fn a_loop_reads_its_constants_from_registers_loaded_before_it() {
    let p = compile(
        "fn cool(n: int) -> float {
            let t = 80.0;
            for i in 0..n { t = t * 0.98 + 0.5; if i % 100000 == 7 { t += 0.5; } }
            return t;
        }
        fn label(n: int) -> int {
            let total = 0;
            let i = 0;
            while i < n { total += len(\"id-\" + string(i) + \"-ok\"); i += 1; }
            return total;
        }",
    );
    // 0.98, 0.5 and 100000 before the loop, nothing loaded in it.
    assert_eq!(loads_in_loop(&p, "cool").1, 0);
    assert!(loads_in_loop(&p, "cool").0 >= 3);
    assert_eq!(loads_in_loop(&p, "label"), (2, 0));
    let mut t = 80.0f64;
    for i in 0..20 {
        t = t * 0.98 + 0.5;
        if i % 100000 == 7 {
            t += 0.5;
        }
    }
    assert_eq!(call(&p, "cool", &[Value::Int(20)]), Value::Float(t));
    assert_eq!(call(&p, "cool", &[Value::Int(0)]), Value::Float(80.0));
    let want: i64 = (0..12).map(|i| format!("id-{i}-ok").len() as i64).sum();
    assert_eq!(call(&p, "label", &[Value::Int(12)]), Value::Int(want));
}

#[test]
fn a_loop_that_waits_keeps_its_loads() {
    let p = compile(
        "var x: float = 0.0;
        $B { loop { x = x * 0.5 + 1.5; wait 10ms; } }
        @Go; #@Go { join $B; }",
    );
    let f = p
        .module()
        .funcs
        .iter()
        .position(|f| f.name == "$B")
        .expect("$B");
    let code = &p.module().funcs[f].code;
    // The loop is the whole body: the constants are loaded in it.
    let top_loads = code
        .iter()
        .take_while(|i| !matches!(i, Instr::MulF { .. }))
        .filter(|i| matches!(i, Instr::LoadK { .. }))
        .count();
    assert_eq!(top_loads, 1, "{code:?}");
}

/// `main` with `locals` lets, then a loop over eight float constants.
fn crowded(locals: usize) -> String {
    let mut s = String::from("fn main(a: int) -> float {\n");
    for k in 0..locals {
        s += &format!("  let x{k} = a + {k};\n");
    }
    s += "  let t = 1.0;\n  for i in 0..a { t = t * 0.5 + 1.5 - 2.5 * 3.5 + 4.5 / 5.5 - 6.5 * 7.5 + 8.5; }\n";
    s += &format!("  return t + float(x{});\n}}\n", locals - 1);
    s
}

#[test]
fn a_body_that_fits_only_without_them_still_compiles() {
    // With few locals the loop's constants are in registers.
    let p = compile(&crowded(10));
    assert_eq!(loads_in_loop(&p, "main").1, 0);
    // The most locals that compile at all: there the constants no longer
    // fit beside them, and the body is compiled with its loads in the loop.
    let most = (200..260)
        .take_while(|&n| rpl_compiler::compile(&crowded(n), "c.rpl").is_ok())
        .last()
        .expect("some fit");
    assert!(most < 259, "{most}: the register limit was never reached");
    let p = compile(&crowded(most));
    assert!(loads_in_loop(&p, "main").1 > 0, "{most} locals");
    let mut t = 1.0f64;
    for _ in 0..3 {
        t = t * 0.5 + 1.5 - 2.5 * 3.5 + 4.5 / 5.5 - 6.5 * 7.5 + 8.5;
    }
    let want = t + (3 + most as i64 - 1) as f64;
    assert_eq!(call(&p, "main", &[Value::Int(3)]), Value::Float(want));
}
