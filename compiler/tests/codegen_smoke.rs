#[test]
fn case_study_compiles_small() {
    let src = include_str!("../../examples/elder_assistant.rpl");
    let c = rpl_compiler::compile(src, "elder_assistant.rpl").expect("compiles");
    let bytes = rpl_bytecode::encode(&c.module);
    println!("{}", rpl_bytecode::disasm::disassemble(&c.module));
    println!("size {}", bytes.len());
    assert_eq!(rpl_bytecode::decode(&bytes).as_ref(), Ok(&c.module));
}
