//! Steady-state heap allocations per tick, counted with a counting
//! allocator. The target: none, for programs that build no strings.

use rpl::{Config, Linker, TickInputs, Value, Vm};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static TRAP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

thread_local! {
    /// Only the measuring thread counts: the test harness runs other tests
    /// on other threads at the same time.
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

// SAFETY: every method forwards to the system allocator with the same
// arguments, so the `GlobalAlloc` contract holds exactly as it does for
// `System`; the counter is a relaxed atomic with no other effect.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        if counting() && TRAP.swap(false, Ordering::Relaxed) {
            eprintln!("{}", std::backtrace::Backtrace::force_capture());
        }
        // SAFETY: forwarded unchanged; the caller upholds `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above, i.e. from `System`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged; `ptr` came from `System`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn vm(src: &str) -> Vm {
    vm_with(src, Config::default())
}

fn vm_with(src: &str, config: Config) -> Vm {
    let module = rpl::compile(src, "alloc.rpl").expect("compiles").module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = Vm::new(rpl::verify(module).expect("verifies"), l, config).expect("links");
    // The invariant checker allocates; what is counted is the tick.
    vm.set_invariant_checks(false);
    vm
}

/// What the counted ticks did: allocations, and the work that ran.
struct Counted {
    allocations: usize,
    ticks: u64,
    instructions: u64,
    threads_run: u64,
    records: usize,
}

/// Allocations over `ticks` ticks after a warm-up. A tick that fails fails
/// the test (after counting stops, so the message allocates nothing that
/// is counted).
fn steady_state(vm: &mut Vm, inputs: impl Fn(u64) -> TickInputs, ticks: u64) -> Counted {
    for t in 0..200 {
        vm.tick(&inputs(t)).expect("tick");
    }
    let all: Vec<TickInputs> = (200..200 + ticks).map(&inputs).collect();
    if std::env::var_os("RPL_TRAP_ALLOC").is_some() {
        TRAP.store(true, Ordering::Relaxed);
    }
    let first = vm.tick_number();
    let (mut instructions, mut threads_run, mut records, mut failed) = (0u64, 0u64, 0usize, None);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    for (i, inp) in all.iter().enumerate() {
        match vm.tick(inp) {
            Ok(r) => {
                instructions += r.stats.instructions + r.stats.bounded_instructions;
                threads_run += r.stats.threads_run as u64;
                records += r.records.len();
            }
            Err(e) => {
                failed = Some((i, e));
                break;
            }
        }
    }
    COUNTING.with(|c| c.set(false));
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    TRAP.store(false, Ordering::Relaxed);
    if let Some((i, e)) = failed {
        panic!("counted tick {i} failed: {e}");
    }
    Counted {
        allocations,
        ticks: vm.tick_number() - first,
        instructions,
        threads_run,
        records,
    }
}

/// [`steady_state`] of a program whose rule on `@Go`, raised on the first
/// tick, starts everything.
fn steady_after_go(vm: &mut Vm, ticks: u64) -> Counted {
    let go = vm.module().event("Go").expect("Go");
    steady_state(
        vm,
        |t| TickInputs {
            events: if t == 0 { vec![(go, vec![])] } else { vec![] },
            ..TickInputs::default()
        },
        ticks,
    )
}

#[test]
fn the_tick_allocates_nothing_in_steady_state() {
    // Behaviours that wait, compute and take turns at a resource; a timer;
    // no strings and no events with values.
    let src = "var n: int = 0;
        resource arm;
        @Go; @Beat every 20ms;
        $Counter { loop { n += 1; wait 10ms; } }
        $Worker uses arm { loop { for i in 0..50 { n += i; } wait 30ms; } }
        #@Go { join $Counter; join $Worker; }
        #@Beat { }";
    let mut v = vm(src);
    let allocs = steady_after_go(&mut v, 1000);
    assert_eq!(allocs.ticks, 1000);
    // Counter runs every tick, Worker every third; both compute.
    assert!(allocs.threads_run >= 1300, "{} runs", allocs.threads_run);
    assert!(
        allocs.instructions >= 20_000,
        "{} instructions",
        allocs.instructions
    );
    assert!(allocs.records >= 2000, "{} records", allocs.records);
    assert_eq!(
        allocs.allocations, 0,
        "steady-state ticks allocated {} times in 1000 ticks",
        allocs.allocations
    );
}

#[test]
fn idle_ticks_allocate_nothing() {
    let mut v = vm(include_str!("../examples/elder_assistant.rpl"));
    let allocs = steady_state(
        &mut v,
        |t| TickInputs {
            sensors: if t == 0 {
                vec![(rpl::SensorId(0), Value::Float(1.0))]
            } else {
                vec![]
            },
            ..TickInputs::default()
        },
        1000,
    );
    assert_eq!(allocs.ticks, 1000, "every counted tick ran");
    assert_eq!(allocs.allocations, 0);
}

/// 10,000 behaviours that sleep 1 to 7 ticks and wake, about 2,600 a
/// tick: the sleepers and the ready queue churn, and allocate nothing.
#[test]
fn ten_thousand_waking_behaviours_allocate_nothing() {
    let n = 10_000;
    let mut src = String::from("var n: int = 0;\n@Go;\n");
    for i in 0..n {
        src.push_str(&format!(
            "$W{i} {{ loop {{ n += 1; wait {}ms; }} }}\n",
            (i % 7 + 1) * 10
        ));
    }
    src.push_str("#@Go {\n");
    for i in 0..n {
        src.push_str(&format!("join $W{i};\n"));
    }
    src.push_str("}\n");
    let mut config = Config::default();
    config.limits.threads = 2 * n;
    let mut v = vm_with(&src, config);
    let allocs = steady_after_go(&mut v, 200);
    assert_eq!(allocs.ticks, 200);
    assert!(
        allocs.threads_run >= 200 * 2_000,
        "{} runs",
        allocs.threads_run
    );
    assert_eq!(
        allocs.allocations, 0,
        "{} allocations in 200 ticks of {} behaviour runs",
        allocs.allocations, allocs.threads_run
    );
}

/// A host that writes four unchanged sensors straight into the VM each
/// tick (`Vm::write`, a kept `rpl::Str` for the string) allocates nothing,
/// and its ticks stay idle (issue 35's "four unchanged sensors").
#[test]
fn unchanged_sensor_writes_into_the_vm_allocate_nothing() {
    let mut v = vm(
        "sensor a: int; sensor b: float; sensor c: bool; sensor d: string;
        @Go; $B { wait 24h; } #@Go { join $B; }",
    );
    let (a, b) = (v.sensor::<i64>("a").unwrap(), v.sensor::<f64>("b").unwrap());
    let (c, d) = (
        v.sensor::<bool>("c").unwrap(),
        v.sensor::<rpl::Str>("d").unwrap(),
    );
    let text = rpl::Str::unmetered("idle");
    let none = TickInputs::default();
    for _ in 0..200 {
        v.write(a, 3);
        v.write(b, 0.5);
        v.write(c, true);
        v.write(d, text.clone());
        v.tick(&none).expect("tick");
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut runs = 0;
    COUNTING.with(|x| x.set(true));
    for _ in 0..1000 {
        v.write(a, 3);
        v.write(b, 0.5);
        v.write(c, true);
        v.write(d, text.clone());
        runs += v.tick(&none).map_or(1, |r| r.stats.threads_run);
    }
    COUNTING.with(|x| x.set(false));
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed) - before, 0);
    assert_eq!(runs, 0, "every tick idle");
}
