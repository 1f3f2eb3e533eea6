//! A record element read only by its fields. `let p = xs[i];` followed by
//! reads of `p.x` and `p.y` would copy the element out of the list (an
//! atomic reference count, and another when `p` is next written) only to
//! read two numbers from it. Where nothing reads `p` whole or writes it,
//! the `let` is one `Unpack`: each field of the element goes to a register
//! of its own, and `p.x` reads its register. The value is the same (a
//! record is a value: `p` is a copy either way), and so is the fault of
//! an index out of range, at the `let`.
//!
//! The debug section names the field registers `p.x`, `p.y`: there is no
//! register holding `p` itself.

use crate::ast::{Expr, ExprKind, NameRef, Part, Stmt, StmtKind};

/// The most fields an unpacked record has: each is a register for the
/// local's whole scope.
pub(super) const UNPACK_MOST: usize = 8;

/// Whether `stmts` (the rest of the block of `let` local `id`: its scope)
/// read the local only by its fields and never write it.
pub(super) fn fields_only(stmts: &[Stmt], id: u32) -> bool {
    stmts.iter().all(|s| stmt(s, id))
}

fn stmt(s: &Stmt, id: u32) -> bool {
    if let StmtKind::Assign { target, .. } = &s.kind {
        if rooted(target, id) {
            return false;
        }
    }
    let mut ok = true;
    s.for_each_part(&mut |p| {
        ok &= match p {
            Part::Expr(e) => expr(e, id),
            Part::Block(b) => fields_only(&b.stmts, id),
        }
    });
    ok
}

fn expr(e: &Expr, id: u32) -> bool {
    match &e.kind {
        ExprKind::Field(base, ..) if is_local(base, id) => true,
        ExprKind::Name(..) if is_local(e, id) => false,
        // A method on the local or a part of it may write it (`p.stops.push`).
        ExprKind::Method(recv, ..) if rooted(recv, id) => false,
        _ => {
            let mut ok = true;
            e.for_each_child(&mut |c| ok &= expr(c, id));
            ok
        }
    }
}

/// Whether `e` is local `id`.
pub(super) fn is_local(e: &Expr, id: u32) -> bool {
    matches!(&e.kind, ExprKind::Name(_, r) if r.get() == NameRef::Local(id))
}

/// Whether `e` is local `id` or a field or element of it.
fn rooted(e: &Expr, id: u32) -> bool {
    match &e.kind {
        ExprKind::Field(b, ..) | ExprKind::Index(b, _) => rooted(b, id),
        _ => is_local(e, id),
    }
}
