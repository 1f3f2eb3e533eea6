//! Hostile-input finding 4: past 65,535 table entries the compiler used to
//! truncate indices to 16 bits (`v69999 = 123456` also wrote `v4463`), and
//! `rpl check` accepted programs the loader refuses. Every table, list and
//! string is now held to the format's limits (`rpl_bytecode::limits`),
//! with an E0014 at the declaration that goes past them.

use rpl_compiler::{compile, Code};

fn too_large(src: &str) -> rpl_compiler::Diagnostic {
    let Err(diags) = compile(src, "big.rpl") else {
        panic!("past the format's limits, but it compiled");
    };
    diags
        .into_iter()
        .find(|d| d.code == Code::TooLarge)
        .expect("an E0014")
}

fn line_of(src: &str, d: &rpl_compiler::Diagnostic) -> usize {
    src[..d.span.start as usize].matches('\n').count() + 1
}

#[test]
fn more_globals_than_16_bit_indices_is_an_error_at_the_first_one_past() {
    let n = 70_000;
    let mut src = String::with_capacity(n * 24);
    for i in 0..n {
        src += &format!("var v{i}: int = 0;\n");
    }
    src += "$B { v69999 = 123456; }\n";
    let d = too_large(&src);
    assert!(d.message.contains("70000 globals"), "{}", d.message);
    assert_eq!(line_of(&src, &d), 65_536, "the 65,536th global");
}

#[test]
fn more_events_than_the_format_holds_is_an_error() {
    let mut src = String::new();
    for i in 0..65_600 {
        src += &format!("@E{i};\n");
    }
    let d = too_large(&src);
    // Event 0 is the runtime's @Fault, so @E65534 is the 65,536th event.
    assert!(d.message.contains("65601 events"), "{}", d.message);
    assert_eq!(line_of(&src, &d), 65_535);
}

#[test]
fn lists_past_255_are_errors_at_their_declaration() {
    let params: Vec<String> = (0..300).map(|i| format!("p{i}: int")).collect();
    let src = format!("fn wide({}) -> int {{ return p0; }}\n", params.join(", "));
    let d = too_large(&src);
    assert!(
        d.message.contains("300 parameters of `wide`"),
        "{}",
        d.message
    );
    let outs: Vec<String> = (0..300).map(|i| format!("o{i}: int")).collect();
    let src = format!("\n@Wide ({});\n", outs.join(", "));
    let d = too_large(&src);
    assert!(d.message.contains("300 values of `@Wide`"), "{}", d.message);
    assert_eq!(line_of(&src, &d), 2);
}

#[test]
fn a_string_constant_past_1_mib_is_an_error() {
    let src = format!("var s: string = \"{}\";\n", "a".repeat((1 << 20) + 1));
    let d = too_large(&src);
    assert!(
        d.message.contains("bytes in the initial value of `s`"),
        "{}",
        d.message
    );
    assert_eq!(line_of(&src, &d), 1);
    let src = format!("$B {{ log(\"{}\"); }}\n", "a".repeat((1 << 20) + 1));
    let d = too_large(&src);
    assert!(
        d.message.contains("bytes in string constant"),
        "{}",
        d.message
    );
}

#[test]
fn a_program_at_the_limits_compiles_and_loads() {
    let params: Vec<String> = (0..255).map(|i| format!("p{i}: int")).collect();
    let src = format!("fn wide({}) -> int {{ return p254; }}\n", params.join(", "));
    let m = compile(&src, "edge.rpl")
        .expect("255 parameters fit")
        .module;
    let bytes = rpl_bytecode::encode(&m);
    assert_eq!(rpl_bytecode::decode(&bytes).expect("loads"), m);
}
