//! The case study's module: small, complete, and the same after a round
//! trip through the file format.

#[test]
fn case_study_compiles_small() {
    let src = include_str!("../../../examples/elder_assistant.rpl");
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

/// Issue 33: a record literal places each field at its position in the
/// type, whatever order the source writes them in: `P { y: a, x: b }`
/// puts `b` (r1) in the first field's register and `a` (r0) in the second.
/// (A planted bug placing them in source order set `x = a` silently, and
/// only the differential generator noticed, by chance.)
#[test]
fn a_record_literal_places_fields_by_declaration() {
    let src =
        "type P = { x: int, y: int };\nfn f(a: int, b: int) -> P { return P { y: a, x: b }; }\n";
    let m = rpl_compiler::compile(src, "r.rpl")
        .expect("compiles")
        .module;
    let code = &m.funcs.iter().find(|f| f.name == "f").expect("f").code;
    use rpl_bytecode::instr::{Instr, Reg};
    let make = code
        .iter()
        .position(|i| matches!(i, Instr::MakeRecord { .. }))
        .expect("MakeRecord");
    let Instr::MakeRecord { dst: Reg(base), .. } = code[make] else {
        unreachable!()
    };
    let source_of = |r: u8| {
        code[..make].iter().rev().find_map(|i| match i {
            Instr::Move { dst, src } if dst.0 == r => Some(src.0),
            _ => None,
        })
    };
    assert_eq!(source_of(base), Some(1), "x is b");
    assert_eq!(source_of(base + 1), Some(0), "y is a");
}
