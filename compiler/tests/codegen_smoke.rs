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
