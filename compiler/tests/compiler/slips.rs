//! Syntax errors that are known slips (a keyword as a name, a unit from
//! another language, `elif`, `++`, `=` for `==`, a missing `;`) are said
//! as what to write instead, once, without the errors that follow from
//! them.

use rpl_compiler::{check, Diagnostic};

/// The errors of `src`, as (message, help).
fn errors(src: &str) -> Vec<(String, String)> {
    check(src)
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .map(|d: &Diagnostic| (d.message.clone(), d.help.clone().unwrap_or_default()))
        .collect()
}

fn one(src: &str, message: &str, help: &str) {
    let e = errors(src);
    assert_eq!(e.len(), 1, "{src}: {e:#?}");
    assert_eq!(e[0].0, message, "{src}");
    assert!(e[0].1.contains(help), "{src}: help {:?}", e[0].1);
}

#[test]
fn a_keyword_as_a_name_says_so_and_its_declaration_does_not_cascade() {
    one(
        "extern fn fan(on: bool);\n$A { fan(true); }\n",
        "`on` is a keyword and cannot be a name",
        "such as `on_`",
    );
    one(
        "fn f(wait: int) -> int { return 1; }\n$A { let x = f(2); }\n",
        "`wait` is a keyword and cannot be a name",
        "`wait_`",
    );
}

#[test]
fn unknown_duration_units_name_the_units() {
    for (src, unit) in [
        ("$A { wait 1sec; }", "`sec` in `1sec`"),
        ("$A { wait 2hr; }", "`hr` in `2hr`"),
        ("$A { wait 1m; }", "`m` in `1m`"),
        ("$A { wait 3secs; }", "`secs` in `3secs`"),
    ] {
        one(
            src,
            &format!("unknown duration unit {unit}"),
            "us, ms, s, min and h",
        );
    }
    // Three on one line are three errors, and nothing else.
    assert_eq!(errors("$A { wait 1sec; wait 2hr; wait 1m; }").len(), 3);
    assert!(errors("$A { wait 100us; wait 1h30min; }").is_empty());
}

#[test]
fn a_one_digit_hour_suggests_two() {
    one(
        "@V at 9:00;",
        "a time of day needs two-digit hours",
        "write `09:00`",
    );
    one(
        "@V at 7:30;",
        "a time of day needs two-digit hours",
        "write `07:30`",
    );
}

#[test]
fn habits_of_other_languages() {
    one(
        "$A { let x = 1; if x = 2 { } }",
        "unexpected `=`",
        "to compare, write `==`",
    );
    one(
        "$A { let n = 1; n++; }",
        "RPL has no `++`",
        "write `n += 1;`",
    );
    one(
        "$A { let x = 1; if x == 2 { } elif x == 3 { } }",
        "RPL has no `elif`",
        "write `else if`",
    );
}

#[test]
fn a_missing_semicolon_points_at_the_end_of_its_line() {
    let src = "$A {\n    let x = 1   // one\n    let y = 2;\n}\n";
    let c = check(src);
    let errs: Vec<&Diagnostic> = c.diagnostics.iter().filter(|d| d.is_error()).collect();
    assert_eq!(errs.len(), 1, "{errs:#?}");
    assert_eq!(errs[0].message, "missing `;`");
    // Right after `1`, before the comment.
    assert_eq!(errs[0].span.start as usize, src.find("1   //").unwrap() + 1);
    assert!(errs[0].help.as_deref().unwrap_or("").contains("`;`"));
}

#[test]
fn a_local_of_the_body_around_a_nested_handler_is_explained() {
    let src = "@E;\n@F;\n$B {}\n#@E { let x = 1; @F { join $B; log(x); } }\n";
    let e = errors(src);
    assert_eq!(e.len(), 1, "{e:#?}");
    assert_eq!(e[0].0, "no variable, parameter or sensor named `x`");
    assert!(e[0].1.contains("body around this handler"), "{}", e[0].1);
    assert!(e[0].1.contains("`var`"), "{}", e[0].1);
    // A binding of the outer handler, too.
    let e = errors("@E(n: int);\n@F;\n#@E(n) { @F { log(n); } }\n");
    assert!(e[0].1.contains("body around this handler"), "{e:#?}");
}

#[test]
fn a_literal_of_the_wrong_kind_gets_a_help_that_works() {
    // `int(0.5)` would not do for a global (E0204): the help gives the
    // literal.
    one(
        "var limit: int = 0.5;",
        "expected `int`, found `float`",
        "write `0`, or make it a `float`",
    );
    assert!(
        errors("var speed: float = 2;").is_empty(),
        "an int literal is a float"
    );
    assert!(errors("var limit: int = 0;").is_empty());
}

/// A group nested too deep (E0012) is not read, and nothing is said about
/// its stand-in; the rest of the file is checked as usual.
#[test]
fn nesting_too_deep_hides_no_other_error() {
    let deep = format!("{}true{}", "(".repeat(300), ")".repeat(300));
    let src =
        format!("var flag: bool = {deep};\nvar n: int = nope;\nfn f() -> int {{ return 1.5; }}\n");
    let codes: Vec<&str> = check(&src)
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .map(|d| d.code.as_str())
        .collect();
    // The stand-in is an `int` where a `bool` is wanted: not reported.
    assert_eq!(codes, ["E0012", "E0102", "E0200"], "{codes:?}");
}
