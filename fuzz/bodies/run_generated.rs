//! Structured input that always builds a valid program: behaviours that
//! wait, emit, loop and share resources; rules with priorities, `>>`,
//! nested handlers, `restart`, and handlers that emit (their own event
//! too, which amplifies); detectors that call a tower of functions (deep
//! bounded calls); a random input scenario. It is compiled, verified and
//! run with the scheduler's invariants checked after every tick (fuzz
//! builds keep debug assertions); nothing may panic and no tick may pass
//! any of its per-tick limits.

use arbitrary::{Arbitrary, Unstructured};
use rpl_bytecode::Value;
use rpl_vm::{Config, Linker, TickInputs, Vm};

fn pick<'a>(u: &mut Unstructured, items: &[&'a str]) -> arbitrary::Result<&'a str> {
    Ok(items[u.choose_index(items.len())?])
}

fn program(u: &mut Unstructured) -> arbitrary::Result<String> {
    let nb = u.int_in_range(1..=5)?;
    let ne = 4;
    let mut s = String::from("sensor s: int;\nvar g: int = 0;\nresource r0, r1;\n");
    for e in 0..ne {
        s += &format!("@E{e} (n: int);\n");
    }
    // A tower of functions: each calls the one below `k` times, so the
    // detector's bound grows as k^depth (the bounded-code budget caps it).
    let depth = u.int_in_range(0..=5)?;
    let k = u.int_in_range(1..=9)?;
    s += "fn f0(x: int) -> int { return x + 1; }\n";
    for d in 1..=depth {
        let calls: String = (0..k).map(|_| format!("y = f{}(y); ", d - 1)).collect();
        s += &format!("fn f{d}(x: int) -> int {{ let y = x; {calls}return y; }}\n");
    }
    s += &format!("@D [s] {{ when f{depth}(s) > 3 {{ fire(); }} }}\n");
    for b in 0..nb {
        let uses = pick(u, &["", "uses r0", "uses r1", "uses r0, r1"])?;
        let mut body = String::new();
        for _ in 0..u.int_in_range(1..=5)? {
            body += &match u.int_in_range(0..=5)? {
                0 => format!("wait {}ms; ", u.int_in_range(1..=50)?),
                1 => format!("emit E{}(g); ", u.int_in_range(0..=ne - 1)?),
                2 => format!("for i in 0..{} {{ g += i; }} ", u.int_in_range(0..=300)?),
                3 => "wait until s > 1; ".to_owned(),
                4 => format!("g = g / {}; ", u.int_in_range(0..=3)?),
                _ => "g += 1; ".to_owned(),
            };
        }
        if bool::arbitrary(u)? {
            body = format!("loop {{ {body} wait 10ms; }}");
        }
        s += &format!("$B{b} {uses} {{ {body} }} on suspend {{ g += 1; }}\n");
    }
    let nr = u.int_in_range(1..=ne)?;
    for r in 0..nr {
        let mut rel = String::new();
        if r > 0 && bool::arbitrary(u)? {
            rel = format!(
                "({}(E{}))",
                pick(u, &[">", ">>"])?,
                u.int_in_range(0..=r - 1)?
            );
        }
        let mut body = String::new();
        for _ in 0..u.int_in_range(1..=3)? {
            let op = pick(u, &["join", "suspend", "resume", "quit", "restart", "emit"])?;
            if op == "emit" {
                body += &format!("emit E{}(g); ", u.int_in_range(0..=ne - 1)?);
            } else {
                body += &format!("{op} $B{}; ", u.int_in_range(0..=nb - 1)?);
            }
        }
        for _ in 0..u.int_in_range(0..=2)? {
            let inner = pick(u, &["quit", "restart", "join"])?;
            body += &format!(
                "@E{} {{ {inner} $B{}; emit E{}(g); @E{} {{ emit E{}(g); emit E{}(g); }} }} ",
                u.int_in_range(0..=ne - 1)?,
                u.int_in_range(0..=nb - 1)?,
                u.int_in_range(0..=ne - 1)?,
                u.int_in_range(0..=ne - 1)?,
                u.int_in_range(0..=ne - 1)?,
                u.int_in_range(0..=ne - 1)?
            );
        }
        s += &format!("#{rel} @E{r} {{ {body}}}\n");
    }
    s += "#@D { join $B0; }\n#@Fault(who, what) { }\n";
    // Now and then, a table at the edge of the format's 65,535 entries: one
    // past it must be refused (E0014), never compiled with a truncated index.
    // (One byte value in 256, and never from exhausted input: a wide
    // program takes seconds under the sanitizers.)
    if u.arbitrary::<u8>()? == 0xA5 {
        let n = u.int_in_range(65_530..=65_540u32)?;
        let mut wide = String::with_capacity(n as usize * 24);
        for i in 0..n {
            wide += &format!("var w{i}: int = {i};\n");
        }
        s = wide + &s + &format!("$Wide {{ w{} = 123456; g = w{}; }}\n", n - 1, n - 2);
    }
    Ok(s)
}

/// Whether the program declares more globals than a table holds.
fn too_wide(src: &str) -> bool {
    src.matches("\nvar w").count() + usize::from(src.starts_with("var w"))
        > rpl_bytecode::limits::MAX_TABLE - 1
}

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let Ok(src) = program(&mut u) else { return };
    let module = match rpl_compiler::compile(&src, "gen.rpl") {
        Ok(c) if too_wide(&src) => panic!("{} globals compiled", c.module.globals.len()),
        Ok(c) => c.module,
        Err(d) if too_wide(&src) => {
            assert!(d.iter().any(|d| d.code.as_str() == "E0014"), "{d:?}");
            return;
        }
        Err(d) => panic!("the generator made an invalid program:\n{src}\n{d:?}"),
    };
    let program = rpl_vm::verify(module)
        .unwrap_or_else(|e| panic!("compiled code failed verification: {e}\n{src}"));
    let mut linker = Linker::new();
    linker.allow_missing = true;
    let budget = 5_000;
    let mut config = Config {
        budget,
        slice: 700,
        bounded_budget: 200_000,
        ..Config::default()
    };
    config.limits.queued_events = 64;
    let mut vm = Vm::new(program, linker, config.clone()).expect("links");
    for _ in 0..60 {
        let mut inputs = TickInputs::default();
        if let Ok(true) = bool::arbitrary(&mut u) {
            let e = u.int_in_range(1..=4u32).unwrap_or(1);
            inputs.events.push((rpl::EventId(e), vec![Value::Int(0)]));
        }
        if let Ok(v) = u.int_in_range(0..=6i64) {
            inputs.sensors.push((rpl::SensorId(0), Value::Int(v)));
        }
        let report = vm.tick(&inputs).expect("inputs fit the program");
        assert!(report.stats.instructions <= budget);
        assert!(report.stats.bounded_instructions <= config.bounded_budget);
        let occurrences = report
            .records
            .iter()
            .filter(|r| matches!(r.body, rpl_vm::sched::trace::Body::Event { .. }))
            .count();
        // Emitted and raised: at most the queue limit; plus one host event,
        // the detector and no timers.
        assert!(
            occurrences <= config.limits.queued_events + 2,
            "{occurrences} occurrences"
        );
    }
}
