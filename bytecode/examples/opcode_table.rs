fn main() {
    print!("{}", rpl_bytecode::disasm::opcode_table_markdown());
}
