//! `spec/bytecode.md` prints the instruction table exactly as the code
//! defines it.

#[test]
fn spec_opcode_table_matches_the_code() {
    let doc = include_str!("../../spec/bytecode.md");
    let start = doc.find("<!-- BEGIN OPCODES -->\n").expect("begin marker")
        + "<!-- BEGIN OPCODES -->\n".len();
    let end = doc.find("<!-- END OPCODES -->").expect("end marker");
    assert_eq!(
        &doc[start..end],
        rpl_bytecode::disasm::opcode_table_markdown(),
        "spec/bytecode.md is stale: run `cargo run -p rpl-bytecode --example opcode_table`"
    );
}
