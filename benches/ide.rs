//! The editor's keystroke: `rpl lsp` re-checks the whole text on every
//! change (full sync), then answers. `cargo bench --bench ide`; the target
//! is 50 ms for a 10,000-line file (issue 18).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

mod programs;
use programs::generated;

fn bench_keystroke(c: &mut Criterion) {
    let big = generated(10_000);
    // A keystroke in the middle: one character of a name changed.
    let at = big.len() / 2;
    let at = big[at..].find("f2").map_or(at, |i| at + i + 1);
    let mut edited = big.clone();
    edited.replace_range(at..at + 1, "3");
    let case = include_str!("../examples/elder_assistant.rpl");
    let hover_at = case.find("battery < 0.2").expect("a use") + 2;
    let mut g = c.benchmark_group("ide");
    // The server frees the analysis it replaces on another thread, so the
    // drop is outside the keystroke here too.
    g.bench_function(BenchmarkId::new("keystroke", "generated_10k_lines"), |b| {
        b.iter_with_large_drop(|| {
            let a = rpl_ide::Analysis::new(std::hint::black_box(&edited), None);
            let n = a.hover(at).map(|h| h.1.len());
            (a, n)
        })
    });
    // The compiler's part of it, for the ratio.
    g.bench_function(BenchmarkId::new("check_only", "generated_10k_lines"), |b| {
        b.iter_with_large_drop(|| rpl_compiler::check(std::hint::black_box(&edited)))
    });
    g.bench_function(BenchmarkId::new("keystroke", "case_study"), |b| {
        b.iter(|| {
            let a = rpl_ide::Analysis::new(std::hint::black_box(case), None);
            a.hover(hover_at).map(|h| h.1.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench_keystroke);
criterion_main!(benches);
