//! Front-end throughput: lex + parse + check.
//!
//! `cargo bench --bench compile`. Two inputs: the paper's case study, and a
//! generated 10,000-line program that uses every kind of item.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

mod programs;
use programs::generated;

const CASE_STUDY: &str = include_str!("../examples/elder_assistant.rpl");

fn bench_compile(c: &mut Criterion) {
    let big = generated(10_000);
    let lines = big.lines().count();
    let checked = rpl_compiler::check(&big);
    assert!(
        !checked.has_errors(),
        "generated program must be valid: {:?}",
        checked.diagnostics.first()
    );

    let mut g = c.benchmark_group("compile");
    g.throughput(Throughput::Elements(CASE_STUDY.lines().count() as u64));
    g.bench_function(BenchmarkId::new("check", "case_study"), |b| {
        b.iter(|| rpl_compiler::check(std::hint::black_box(CASE_STUDY)))
    });
    g.throughput(Throughput::Elements(lines as u64));
    g.bench_function(BenchmarkId::new("check", "generated_10k_lines"), |b| {
        b.iter(|| rpl_compiler::check(std::hint::black_box(&big)))
    });
    g.bench_function(BenchmarkId::new("parse", "generated_10k_lines"), |b| {
        b.iter(|| rpl_compiler::parser::parse(std::hint::black_box(&big)))
    });
    g.bench_function(BenchmarkId::new("lex", "generated_10k_lines"), |b| {
        b.iter(|| rpl_compiler::lexer::tokenize(std::hint::black_box(&big)))
    });
    g.finish();
}

criterion_group!(benches, bench_compile);
criterion_main!(benches);
