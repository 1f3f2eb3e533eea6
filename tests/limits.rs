//! Issue 32: the loader refuses what the compiler refuses, for modules
//! that did not come from it.

/// A module whose types nest past `MAX_TYPE_DEPTH` is refused by the
/// verifier (a record nesting 40,000 deep overflowed the stack at run
/// time, from bytecode as from source).
#[test]
fn the_verifier_refuses_types_nested_too_deep() {
    let max = rpl_bytecode::limits::MAX_TYPE_DEPTH;
    let mut src = String::from("type T0 = { x: int };\n");
    for i in 1..max {
        src.push_str(&format!("type T{i} = {{ x: T{} }};\n", i - 1));
    }
    src.push_str(&format!("sensor s: T{};\n", max - 1));
    let mut m = rpl_compiler::compile(&src, "ok.rpl")
        .expect("compiles")
        .module;
    assert!(rpl_vm::verify(m.clone()).is_ok(), "at the limit it loads");
    let last = m.types.len() as u16 - 1;
    m.types.push(rpl_bytecode::TypeDef::Record {
        name: "Deeper".into(),
        fields: vec![("x".into(), rpl_bytecode::Type::Record(last))],
    });
    let e = rpl_vm::verify(m).expect_err("refused");
    assert!(e.to_string().contains("nests"), "{e}");
}
