//! Generated programs shared by the front-end benches (`compile.rs`,
//! `ide.rs`).
#![allow(dead_code)]

use std::fmt::Write;

/// A program of about `lines` lines: blocks of 20 lines, each with a
/// function, two events, two behaviours and two rules.
pub fn generated(lines: usize) -> String {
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
