//! Bytes as a record file (`rpl run --record`): parsed, and when it parses,
//! replayed on a small program under the header's configuration. A lying
//! or cut record must be refused with a line, never panic and never run
//! for ever (the `mark` lines bound the ticks by the file's size).

const PROGRAM: &str = "sensor s: int; extern async fn go(n: int) -> bool; extern fn say(n: int);
    @D [s] { when s > 2 { fire(); } } @E (n: int);
    $B { let ok = go(1); say(1); wait 20ms; }
    #@D { join $B; } #@E(n) { say(n); }";

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(rec) = rpl_harness::record::Record::parse(text) else {
        return;
    };
    // Bounded by construction: at most 2^20 ticks per line of the file.
    assert!(rec.ticks <= (text.lines().count() as u64 + 1) << 20);
    let module = rpl::compile(PROGRAM, "fuzz.rpl")
        .expect("the fixed program compiles")
        .module;
    let program = rpl::verify(module).expect("verifies");
    let _ = rec.replay(program);
}
