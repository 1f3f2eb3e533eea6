//! The time-travel debugger on the case study's day: one step back, one
//! step forward and a reverse continue, from the `fire` of `@BatteryLow`
//! at 11:59:10 (tick 1,081,001 of 8,640,000), a reverse continue three
//! hours back to `@Every9AM`, against replaying the whole day in the same
//! run. `cargo bench --bench debug`. The target:
//! a step back under 100 ms. The checkpoints' count and bytes are printed.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use rpl_debug::{Breakpoint, Move, Pos, Session};
use rpl_harness::record::{record_run, Record};
use rpl_harness::runner::Runner;
use rpl_harness::scenario::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// Live heap bytes, for what the checkpoints hold.
struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed to the system allocator unchanged; the
// counter is only added to and taken from.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size(), Ordering::Relaxed);
        // SAFETY: the caller's layout, as `GlobalAlloc::alloc` requires.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: `p` came from `alloc` with this layout.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// The live heap a session holds after running to `@BatteryLow`, with a
/// checkpoint every `every` re-run ticks: (bytes, checkpoints).
fn held(program: &rpl::Verified, rec: &Record, every: u64) -> (usize, usize) {
    let before = LIVE.load(Ordering::Relaxed);
    let mut s = Session::new(program.clone(), rec.clone()).expect("a session");
    s.set_checkpoint_every(every);
    let m = s.module().clone();
    s.breakpoints
        .list
        .push(Breakpoint::parse(&m, &rec.config, "@BatteryLow").expect("a breakpoint"));
    s.forward(Move::Continue).expect("runs to @BatteryLow");
    let bytes = LIVE.load(Ordering::Relaxed).saturating_sub(before);
    (bytes, s.checkpoints().0)
}

fn day() -> (rpl::Verified, Record) {
    let src = std::fs::read_to_string("examples/elder_assistant.rpl").expect("the case study");
    let module = rpl::compile(&src, "examples/elder_assistant.rpl")
        .expect("compiles")
        .module;
    let program = rpl::verify(module).expect("verifies");
    let text = std::fs::read_to_string("examples/elder_assistant.toml").expect("its scenario");
    let sc = Scenario::parse(&text, "elder_assistant.toml", program.module()).expect("parses");
    let mut runner = Runner::new(program.clone(), sc, rpl::Config::default()).expect("links");
    let rec = record_run(&mut runner, "examples/elder_assistant.rpl").expect("runs");
    (program, Record::parse(&rec).expect("reads"))
}

fn debug(c: &mut Criterion) {
    let (program, rec) = day();
    let (plain, _) = held(&program, &rec, u64::MAX);
    let (kept, n) = held(&program, &rec, rpl_debug::session::CHECKPOINT_EVERY);
    eprintln!(
        "a session at @BatteryLow holds {plain} bytes without checkpoints, {kept} with {n} \
         (every {} re-run ticks that ran code): {} bytes a checkpoint",
        rpl_debug::session::CHECKPOINT_EVERY,
        kept.saturating_sub(plain) / n.max(1)
    );
    let mut s = Session::new(program.clone(), rec.clone()).expect("a session");
    let m = s.module().clone();
    s.breakpoints
        .list
        .push(Breakpoint::parse(&m, &rec.config, "@BatteryLow").expect("a breakpoint"));
    s.forward(Move::Continue).expect("runs to @BatteryLow");
    let fire: Pos = s.pos();
    // $BatteryCharging's first line: two rules and a join later.
    s.forward(Move::StepIn).expect("steps");
    s.forward(Move::StepOver).expect("steps");
    s.forward(Move::StepIn).expect("steps");
    let charging = s.pos();
    // The set-up (not timed) and the move (timed) both drive the session.
    let s = std::cell::RefCell::new(s);
    let mut g = c.benchmark_group("debug_day");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.bench_function("step_back", |b| {
        b.iter_batched(
            || s.borrow_mut().goto(charging).expect("goto"),
            |()| s.borrow_mut().back(Move::StepIn).expect("back"),
            BatchSize::PerIteration,
        )
    });
    g.bench_function("step_forward", |b| {
        b.iter_batched(
            || s.borrow_mut().goto(fire).expect("goto"),
            |()| s.borrow_mut().forward(Move::StepIn).expect("forward"),
            BatchSize::PerIteration,
        )
    });
    g.bench_function("reverse_continue", |b| {
        b.iter_batched(
            || s.borrow_mut().goto(charging).expect("goto"),
            |()| {
                s.borrow_mut()
                    .back(Move::Continue)
                    .expect("reverse continue")
            },
            BatchSize::PerIteration,
        )
    });
    // Three hours back: the 9 AM reminder, across every checkpoint
    // window in between.
    g.bench_function("reverse_continue_3h", |b| {
        b.iter_batched(
            || {
                let mut s = s.borrow_mut();
                s.goto(charging).expect("goto");
                s.breakpoints.list =
                    vec![Breakpoint::parse(&m, &rec.config, "@Every9AM").expect("a breakpoint")];
            },
            |()| {
                let stop = s
                    .borrow_mut()
                    .back(Move::Continue)
                    .expect("reverse continue");
                assert!(stop.pos.tick < 10_000, "{stop:?}");
            },
            BatchSize::PerIteration,
        )
    });
    g.bench_function("replay_whole_day", |b| {
        b.iter(|| rec.replay(program.clone()).expect("replays"))
    });
    g.finish();
    let (n, bytes) = s.borrow().checkpoints();
    eprintln!(
        "checkpoints: {n}, holding {bytes} bytes of values (every {} re-run ticks that ran code)",
        rpl_debug::session::CHECKPOINT_EVERY
    );
}

criterion_group!(benches, debug);
criterion_main!(benches);
