fn main() {
    println!("cargo:rerun-if-changed=src/grammar.lalrpop");
    lalrpop::process_root().expect("the lalrpop grammar must build");
}
