//! Issue 32, item 2: E0014 where the format's limits are passed, at the
//! declaration: an enum of 65,536 variants (it passed `rpl check` and then
//! failed verification), and too many functions (it pointed at 1:1).

#[test]
fn an_enum_past_the_format_is_e0014_at_the_enum() {
    let variants: Vec<String> = (0..65_536).map(|i| format!("V{i}")).collect();
    let src = format!("var x: int = 0;\nenum Big {{ {} }}\n", variants.join(", "));
    let t = std::time::Instant::now();
    let errs = rpl_compiler::compile(&src, "big.rpl").expect_err("refused");
    let e = errs
        .iter()
        .find(|d| d.code.to_string() == "E0014")
        .unwrap_or_else(|| panic!("{errs:?}"));
    assert!(e.message.contains("65536 variants"), "{}", e.message);
    assert_eq!(&src[e.span.start as usize..e.span.end as usize], "Big");
    assert!(
        t.elapsed() < std::time::Duration::from_secs(20),
        "{:?}",
        t.elapsed()
    );
}

#[test]
fn too_many_functions_is_e0014_at_a_function() {
    let src: String = (0..65_600).map(|i| format!("fn f{i}() {{ }}\n")).collect();
    let errs = rpl_compiler::compile(&src, "many.rpl").expect_err("refused");
    let e = errs
        .iter()
        .find(|d| d.code.to_string() == "E0014")
        .unwrap_or_else(|| panic!("{:?}", &errs[..errs.len().min(3)]));
    assert!(e.span.start > 0, "not at 1:1: {}", e.message);
    assert!(
        src[e.span.start as usize..].starts_with('f'),
        "at a function's name"
    );
}

/// Issue 32, item 2: records nesting past the limit are E0014 at the
/// first type past it (40,000 deep passed check and overflowed the stack
/// at run time); the verifier refuses such a module from bytecode too.
#[test]
fn types_nest_at_most_the_limit() {
    let max = rpl_bytecode::limits::MAX_TYPE_DEPTH;
    let mut src = String::from("type T0 = { x: int };\n");
    for i in 1..=max {
        src.push_str(&format!("type T{i} = {{ x: T{} }};\n", i - 1));
    }
    // T{max-1} nests `max` deep: allowed; T{max} is one past.
    let errs = rpl_compiler::compile(&src, "deep.rpl").expect_err("refused");
    let e = errs
        .iter()
        .find(|d| d.code.to_string() == "E0014")
        .unwrap_or_else(|| panic!("{errs:?}"));
    assert!(e.message.contains("levels of nesting"), "{}", e.message);
    let at = &src[e.span.start as usize..e.span.end as usize];
    assert_eq!(at, format!("T{max}"));
    // One level less compiles.
    let ok: String = src.lines().take(max).map(|l| format!("{l}\n")).collect();
    assert!(rpl_compiler::compile(&ok, "ok.rpl").is_ok());
}
