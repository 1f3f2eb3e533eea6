//! The case study's module: small, complete, and the same after a round
//! trip through the file format.

#[test]
fn case_study_compiles_small() {
    let src = include_str!("../../examples/elder_assistant.rpl");
    let c = rpl_compiler::compile(src, "elder_assistant.rpl").expect("compiles");
    let m = &c.module;
    let bytes = rpl_bytecode::encode(m);
    // The paper's robot fits in a few KiB of bytecode; a jump in size
    // means codegen started emitting something it should not.
    assert!(bytes.len() < 6 * 1024, "{} bytes", bytes.len());
    let code: usize = m.funcs.iter().map(|f| f.code.len()).sum();
    assert!(code < 600, "{code} instructions");
    // Every declaration of the source has its table entry.
    assert_eq!(m.behaviours.len(), src.matches("\n$").count());
    assert_eq!(m.rules.len(), src.matches("\n#").count());
    let text = rpl_bytecode::disasm::disassemble(m);
    for b in &m.behaviours {
        assert!(
            text.contains(&format!("${}", b.name)),
            "${} missing",
            b.name
        );
    }
    assert_eq!(rpl_bytecode::decode(&bytes).as_ref(), Ok(m));
}

/// The listing names composite types by their source names and shows the
/// type table.
#[test]
fn the_listing_shows_the_type_table() {
    let src = "type P = { x: float, y: float }; enum M { A, B }
        var route: [P; 4] = [P { x: 1.0, y: 2.0 }];
        extern fn go(p: P, m: M);
        fn first() -> P { return route[0]; }";
    let m = rpl_compiler::compile(src, "t.rpl")
        .expect("compiles")
        .module;
    let text = rpl_bytecode::disasm::disassemble(&m);
    for want in [
        "type P = { x: float, y: float }",
        "enum M { A, B }",
        "[P; 4]",
        "route: [P; 4] =",
        "fn go(P, M) -> ()",
        "`first` (Plain { bounded: false }) () -> P",
    ] {
        assert!(text.contains(want), "`{want}` missing:\n{text}");
    }
    assert_eq!(
        rpl_bytecode::decode(&rpl_bytecode::encode(&m)).as_ref(),
        Ok(&m)
    );
}
