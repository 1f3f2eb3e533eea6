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

/// Issue 32, item 2: `rpl disasm` of a module whose list types nest 5,000
/// deep (35 KB; it took 73 s and printed 113 MB) is refused at once: the
/// module is verified before it is listed, and the nesting limit holds.
#[test]
fn disasm_refuses_a_module_nested_too_deep() {
    let mut m = rpl_compiler::compile("var x: int = 0;\n", "a.rpl")
        .expect("compiles")
        .module;
    let base = m.types.len() as u16;
    m.types.push(rpl_bytecode::TypeDef::List {
        elem: rpl_bytecode::Type::Int,
        cap: 2,
    });
    for i in 0..5_000u16 {
        m.types.push(rpl_bytecode::TypeDef::List {
            elem: rpl_bytecode::Type::List(base + i),
            cap: 2,
        });
    }
    let path = std::env::temp_dir().join(format!("rpl-deep-{}.rplc", std::process::id()));
    std::fs::write(&path, rpl_bytecode::encode(&m)).unwrap();
    let t = std::time::Instant::now();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rpl"))
        .arg("disasm")
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("nests"), "{err}");
    assert!(o.stdout.len() < 1024, "nothing listed");
    assert!(
        t.elapsed() < std::time::Duration::from_secs(10),
        "{:?}",
        t.elapsed()
    );
}

/// Issue 32, item 2: 25 record types each holding two of the last, folded
/// as constants, expanded shared values to 2^25 (1.7 KB of source made
/// `rpl check` abort at 6 GB). A constant is now folded within
/// `MAX_CONST_VALUES` values: the first too large is an error at its
/// declaration, and those after it that use it say nothing more.
#[test]
fn a_constant_that_would_fold_too_large_is_an_error() {
    // T0 … T24, each of two of the one before; then C0 … C24 of them.
    let mut src = String::from("type T0 = { a: int, b: int };\n");
    let mut consts = String::from("const C0: T0 = T0 { a: 1, b: 2 };\n");
    for (i, h) in (1..25).map(|i| (i, i - 1)) {
        src.push_str(&format!("type T{i} = {{ a: T{h}, b: T{h} }};\n"));
        consts.push_str(&format!(
            "const C{i}: T{i} = T{i} {{ a: C{h}, b: C{h} }};\n"
        ));
    }
    src.push_str(&consts);
    src.push_str("var g: T24 = C24;\n");
    let d = rpl_compiler::compile(&src, "fold.rpl").expect_err("refused");
    assert_eq!(d.len(), 1, "{d:?}");
    assert!(d[0].message.contains("too large"), "{}", d[0].message);
    // C18 holds 2^19 * 2 - 1 + … values: the first past 2^20.
    let line = src[..d[0].span.start as usize].lines().count();
    assert!(
        src.lines().nth(line - 1).unwrap().starts_with("const C18"),
        "line {line}"
    );
}
