//! Compiles the parser tree-sitter generated from `grammar.js`
//! (`src/parser.c`, committed; `tree-sitter generate` remakes it).
fn main() {
    let src = std::path::Path::new("src");
    let mut c = cc::Build::new();
    c.std("c11").include(src).warnings(false);
    c.file(src.join("parser.c"));
    println!("cargo:rerun-if-changed=src/parser.c");
    c.compile("tree-sitter-rpl");
}
