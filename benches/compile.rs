//! Front-end throughput: lex + parse + check.
//!
//! `cargo bench --bench compile`. Two inputs: the paper's case study, and a
//! generated 10,000-line program that uses every kind of item.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::fmt::Write;

const CASE_STUDY: &str = include_str!("../examples/elder_assistant.rpl");

/// A program of about `lines` lines: blocks of 20 lines, each with a
/// function, two events, two behaviours and two rules.
fn generated(lines: usize) -> String {
    let mut s = String::from("sensor level: float;\nextern fn say(t: string);\nresource r0, r1;\n");
    let blocks = lines / 20;
    for i in 0..blocks {
        let _ = write!(
            s,
            "fn f{i}(x: float, n: int) -> float {{\n\
             \x20   let y = x * 2 + float(n);\n\
             \x20   if y > 10.0 {{ return y - 1; }} else {{ return y + 1; }}\n\
             }}\n\
             @E{i} [level] (v: float) {{\n\
             \x20   when level > 0.5 && f{i}(level, {i}) > 0 {{ fire(level); }}\n\
             }}\n\
             @T{i} every {}s;\n\
             $B{i}(n: int) uses r{} {{\n\
             \x20   for k in 0..n {{ wait 10ms; say(\"step \" + string(k)); }}\n\
             }} on suspend {{ say(\"paused\"); }}\n\
             $C{i} {{ loop {{ wait 1s; if level < 0.1 {{ break; }} }} }}\n\
             #(>(T{i})) @E{i}(v) when v > 0.7 {{\n\
             \x20   join $B{i}(3);\n\
             \x20   @T{i} {{ suspend $B{i}; join $C{i}; }}\n\
             }}\n\
             #@T{i} {{\n\
             \x20   join $C{i};\n\
             }}\n\
             // block {i} ends\n",
            i + 1,
            i % 2
        );
    }
    s
}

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
