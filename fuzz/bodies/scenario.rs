//! Bytes as a scenario file next to a fixed program: parsed against the
//! program, and when it parses, run for at most 300 ticks while a record is
//! written, then the record is parsed back and replayed. A scenario must be
//! refused with a key and a line or run without a panic, and every run it
//! allows must replay bit for bit from its own record.

const PROGRAM: &str = "sensor s: int; sensor t: float; extern async fn go(n: int) -> bool;
    extern fn say(n: int) -> int; extern fn name() -> string;
    @D [s] { when s > 2 { fire(); } } @E (n: int); @Tick every 30ms;
    $B { let ok = go(1); let k = say(1); log(name()); wait 20ms; }
    $C { loop { wait until t > 0.5; emit E(say(2)); wait 10ms; } }
    #@D { join $B; } #@E(n) { restart $B; } #@Tick { join $C; }";

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let module = rpl::compile(PROGRAM, "fuzz.rpl")
        .expect("the fixed program compiles")
        .module;
    let Ok(scenario) = rpl_harness::scenario::Scenario::parse(text, "fuzz.toml", &module) else {
        return;
    };
    let program = rpl::verify(module).expect("verifies");
    let Ok(mut runner) =
        rpl_harness::runner::Runner::new(program.clone(), scenario, rpl_vm::Config::default())
    else {
        return;
    };
    let ticks = runner.ticks().min(300);
    runner.set_ticks(ticks);
    let mut rec =
        rpl_harness::record::Recorder::start(Vec::new(), "fuzz.rpl", &runner).expect("memory");
    for _ in 0..ticks {
        runner.step();
        rec.tick(&runner).expect("memory");
    }
    let bytes = rec.finish(ticks).expect("memory");
    let text = String::from_utf8(bytes).expect("records are UTF-8");
    let record = rpl_harness::record::Record::parse(&text)
        .unwrap_or_else(|e| panic!("a record the runner wrote does not parse: {e}"));
    if let Err(e) = record.replay(program) {
        panic!("a run does not replay from its own record: {e}");
    }
}
