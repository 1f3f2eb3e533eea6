//! The body checker: name resolution inside bodies, static types with local
//! inference, arity, and where each construct may appear.
//!
//! Integer literals adapt to a `float` context (`battery < 0`, `x * 2`), so
//! a robot engineer need not write `0.0`; no other conversion is implicit.

use super::symbols::Symbols;
use crate::ast::*;
use crate::diagnostic::Diagnostic;
use crate::span::Span;
use rpl_bytecode::Type;

mod call;
mod expr;
mod stmt;

/// The kind of body being checked; it decides which statements may appear.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// A script function returning the given type.
    Function(Type),
    /// A behaviour's main body: the only place that may `wait` or call
    /// async externs.
    Behaviour,
    /// An `on suspend/resume/quit` hook.
    Hook,
    /// A SensorEvent detector of the given event.
    Detector(u32),
    /// A rule's body or a nested handler's body.
    Rule,
    /// A global initializer.
    GlobalInit,
}

impl BodyKind {
    fn name(self) -> &'static str {
        match self {
            BodyKind::Function(_) => "a function",
            BodyKind::Behaviour => "a behaviour",
            BodyKind::Hook => "a hook",
            BodyKind::Detector(_) => "a detector",
            BodyKind::Rule => "a rule",
            BodyKind::GlobalInit => "a global initializer",
        }
    }
}

struct Local {
    name: String,
    id: u32,
    ty: Type,
    assignable: bool,
    /// Where its name is declared.
    at: Span,
}

/// Checks one body. Locals are numbered from 0 in order of appearance;
/// parameters (or bindings) come first.
pub struct BodyChecker<'a> {
    syms: &'a Symbols,
    globals: &'a [Type],
    diags: &'a mut Vec<Diagnostic>,
    kind: BodyKind,
    /// In a global's initial value: that global, so that only constants
    /// declared before it are read.
    pub init_of: Option<u32>,
    scopes: Vec<Vec<Local>>,
    next_local: u32,
    loop_depth: u32,
    /// In a nested handler: the names the bodies around it bind, which it
    /// does not see (it runs later, when its event comes).
    pub outer: Vec<String>,
    /// Every local's declaration and use: what an editor's definition,
    /// references and rename of a local are (`Analysis::locals`).
    pub refs: Vec<LocalUse>,
}

/// A local's name where it is declared or used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalUse {
    /// The name's bytes.
    pub at: Span,
    /// Its declaration's name (`at` itself at the declaration).
    pub decl: Span,
    /// Its type.
    pub ty: Type,
}

impl<'a> BodyChecker<'a> {
    pub fn new(
        syms: &'a Symbols,
        globals: &'a [Type],
        diags: &'a mut Vec<Diagnostic>,
        kind: BodyKind,
    ) -> Self {
        BodyChecker {
            syms,
            globals,
            diags,
            kind,
            init_of: None,
            scopes: vec![Vec::new()],
            next_local: 0,
            loop_depth: 0,
            outer: Vec::new(),
            refs: Vec::new(),
        }
    }

    /// Declares a parameter or binding named at `at`; `_` takes a slot but
    /// no name.
    pub fn param(&mut self, name: &str, at: Span, ty: Type) -> u32 {
        self.declare(name, at, ty, false)
    }

    /// The number of local slots the body needs.
    pub fn locals(&self) -> u32 {
        self.next_local
    }

    fn declare(&mut self, name: &str, at: Span, ty: Type, assignable: bool) -> u32 {
        let id = self.next_local;
        self.next_local += 1;
        if name != "_" {
            self.refs.push(LocalUse { at, decl: at, ty });
            self.scopes.last_mut().expect("scope").push(Local {
                name: name.to_owned(),
                id,
                ty,
                assignable,
                at,
            });
        }
        id
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// The local `id` names, if any; the use is recorded in `refs`.
    fn lookup_local(&mut self, id: &Ident) -> Option<&Local> {
        let l = self
            .scopes
            .iter()
            .rev()
            .flat_map(|s| s.iter().rev())
            .find(|l| l.name == id.name)?;
        self.refs.push(LocalUse {
            at: id.span,
            decl: l.at,
            ty: l.ty,
        });
        Some(l)
    }

    // ------------------------------------------------------------ statements

    pub fn block(&mut self, b: &Block) {
        self.scopes.push(Vec::new());
        for s in &b.stmts {
            self.stmt(s);
        }
        self.scopes.pop();
    }
}

/// An expression made only of integer literals and arithmetic, whose type
/// follows its context.
fn is_flexible(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Int(_) => true,
        ExprKind::Unary(UnaryOp::Neg, a) => is_flexible(a),
        ExprKind::Binary(op, a, b) => {
            matches!(
                op,
                BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div | BinaryOp::Rem
            ) && is_flexible(a)
                && is_flexible(b)
        }
        _ => false,
    }
}

/// The result type of `a op b`, if the operator is defined on those types
/// (the operator table, `operators.rs`).
pub fn binary_type(op: BinaryOp, a: Type, b: Type) -> Option<Type> {
    super::operators::binary(op, a, b).map(|r| r.ty)
}

fn conversion_help(got: Type, want: Type) -> String {
    match (got, want) {
        (Type::Int, Type::Float) => "convert with `float(n)`".to_owned(),
        (Type::Float, Type::Int) => "convert with `int(x)` (truncates toward zero)".to_owned(),
        (_, Type::String) => "convert with `string(x)`".to_owned(),
        (Type::Float, Type::Duration) => "make a duration with `seconds(x)`".to_owned(),
        (Type::Int, Type::Duration) => {
            "make a duration with a unit: `500ms`, or `millis_to_duration(n)`".to_owned()
        }
        (Type::Duration, Type::Float) => "convert with `secs(d)`".to_owned(),
        (Type::Duration, Type::Int) => "convert with `millis(d)`".to_owned(),
        _ => format!("a `{want}` is needed here"),
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

fn was_were(n: usize) -> &'static str {
    if n == 1 {
        "was"
    } else {
        "were"
    }
}
