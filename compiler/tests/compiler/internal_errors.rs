//! A name that reaches code generation unresolved is an internal error
//! (E0015) at the name, never a module with a wrong index: until issue 15
//! an unresolved event or behaviour silently became index 0, `@Fault`.

use rpl_compiler::ast::{Item, StmtKind};
use rpl_compiler::{check, codegen, Code};

const SRC: &str = "@Go; @Done; $B { wait 1s; } #@Go { emit Done; join $B; }";

fn with_ids_cleared(clear: fn(&StmtKind)) -> Vec<rpl_compiler::Diagnostic> {
    let c = check(SRC);
    assert!(c.module.is_some(), "the program compiles as written");
    for item in &c.program.items {
        if let Item::Rule(r) = item {
            for s in &r.handler.body.stmts {
                clear(&s.kind);
            }
        }
    }
    codegen::generate(&c.program, &c.analysis, SRC, "t.rpl").expect_err("an internal error")
}

#[test]
fn an_unresolved_emit_is_an_internal_error_at_its_event() {
    let errs = with_ids_cleared(|k| {
        if let StmtKind::Emit { id, .. } = k {
            id.set(None);
        }
    });
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].code, Code::Internal);
    assert_eq!(
        &SRC[errs[0].span.start as usize..errs[0].span.end as usize],
        "Done"
    );
}

#[test]
fn an_unresolved_behaviour_is_an_internal_error_at_its_name() {
    let errs = with_ids_cleared(|k| {
        if let StmtKind::Op { id, .. } = k {
            id.set(None);
        }
    });
    assert_eq!(errs[0].code, Code::Internal);
    assert_eq!(
        &SRC[errs[0].span.start as usize..errs[0].span.end as usize],
        "B"
    );
}

/// A list method is resolved by sema (`ListMethod`); codegen reads it and
/// never matches the name, so one left unresolved is an internal error.
#[test]
fn an_unresolved_list_method_is_an_internal_error_at_its_name() {
    use rpl_compiler::ast::ExprKind;
    let src = "var xs: [int; 4] = []; $B { xs.push(1); }";
    let c = check(src);
    assert!(c.module.is_some());
    for item in &c.program.items {
        if let Item::Behaviour(b) = item {
            for s in &b.body.stmts {
                if let StmtKind::Expr(e) = &s.kind {
                    if let ExprKind::Method(_, _, _, m) = &e.kind {
                        m.set(None);
                    }
                }
            }
        }
    }
    let errs =
        codegen::generate(&c.program, &c.analysis, src, "t.rpl").expect_err("an internal error");
    assert_eq!(errs[0].code, Code::Internal);
    assert_eq!(
        &src[errs[0].span.start as usize..errs[0].span.end as usize],
        "push"
    );
}
