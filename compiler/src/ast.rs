//! The syntax tree, as the parser builds it.
//!
//! Every node carries its [`Span`]. Semantic analysis annotates expressions
//! in place (their type and what a call resolves to) through `Cell`s, so the
//! tree is the single record of a checked program for the code generator.

use crate::span::Span;
use rpl_bytecode::Type;
use rpl_stdlib::NativeId;
use std::cell::Cell;

/// A name as written, with its place.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A whole source file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    pub items: Vec<Item>,
    /// Groups nested too deep to read (`E0012`), each read as an empty
    /// stand-in: a diagnostic that touches one is not reported.
    pub unread: Vec<crate::span::Span>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `import "nav.rpl";`: the loader (`crate::sources`) brings the file's
    /// items into the program.
    Import(ImportDecl),
    Type(TypeDecl),
    Enum(EnumDecl),
    Sensor(SensorDecl),
    Extern(ExternDecl),
    Resource(ResourceDecl),
    Global(GlobalDecl),
    Fn(FnDecl),
    Event(EventDecl),
    Behaviour(BehaviourDecl),
    Rule(RuleDecl),
    /// Text the parser skipped after a syntax error.
    Error(Span),
}

/// A type as written: a name (`int`, `Pose`, `Mode`) or a bounded list
/// (`[Pose; 16]`, whose capacity is a constant expression).
#[derive(Clone, Debug, PartialEq)]
pub enum TypeExpr {
    Named(Ident),
    List {
        elem: Box<TypeExpr>,
        cap: Box<Expr>,
        span: Span,
    },
    /// `{K: V; N}`: a bounded map.
    Map {
        key: Box<TypeExpr>,
        value: Box<TypeExpr>,
        cap: Box<Expr>,
        span: Span,
    },
}

impl TypeExpr {
    pub fn span(&self) -> Span {
        match self {
            TypeExpr::Named(id) => id.span,
            TypeExpr::List { span, .. } | TypeExpr::Map { span, .. } => *span,
        }
    }
}

/// `import "path";`, the path relative to the importing file.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportDecl {
    pub path: String,
    /// The path literal's span.
    pub path_span: Span,
    pub span: Span,
}

/// `type Pose = { x: float, y: float };`
#[derive(Clone, Debug, PartialEq)]
pub struct TypeDecl {
    pub name: Ident,
    pub fields: Vec<Param>,
    pub span: Span,
}

/// `enum Mode { Idle, Patrol }`
#[derive(Clone, Debug, PartialEq)]
pub struct EnumDecl {
    pub name: Ident,
    pub variants: Vec<Ident>,
    pub span: Span,
}

/// `name: type`. The type is optional only on event input parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Ident,
    pub ty: Option<TypeExpr>,
    pub span: Span,
}

/// `sensor battery: float, obstacle: bool;`
#[derive(Clone, Debug, PartialEq)]
pub struct SensorDecl {
    pub sensors: Vec<Param>,
    pub span: Span,
}

/// `extern [async] fn name(params) [-> type];`
#[derive(Clone, Debug, PartialEq)]
pub struct ExternDecl {
    pub is_async: bool,
    pub name: Ident,
    pub params: Vec<Param>,
    pub ret: Option<TypeExpr>,
    pub span: Span,
}

/// `resource legs, arms;`
#[derive(Clone, Debug, PartialEq)]
pub struct ResourceDecl {
    pub names: Vec<Ident>,
    pub span: Span,
}

/// `var name [: type] = constant;`, or `const NAME [: type] = constant;`
/// (a global that cannot be assigned and that later constants and
/// globals may use in their initial values).
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalDecl {
    pub name: Ident,
    pub ty: Option<TypeExpr>,
    pub init: Expr,
    pub span: Span,
    pub is_const: bool,
    /// Its row in the symbol table, once declared (`None` for a
    /// duplicate).
    pub id: Cell<Option<GlobalId>>,
}

/// `fn name(params) [-> type] { body }`
#[derive(Clone, Debug, PartialEq)]
pub struct FnDecl {
    pub name: Ident,
    pub params: Vec<Param>,
    pub ret: Option<TypeExpr>,
    pub body: Block,
    pub span: Span,
    /// As [`GlobalDecl::id`].
    pub id: Cell<Option<FuncId>>,
}

/// A SensorEvent: `@Name [inputs] (outputs) <source>`.
#[derive(Clone, Debug, PartialEq)]
pub struct EventDecl {
    pub name: Ident,
    pub inputs: Vec<Param>,
    pub outputs: Vec<Param>,
    pub source: EventSource,
    pub span: Span,
    /// As [`GlobalDecl::id`], as the one event id of the module.
    pub id: Cell<Option<EventId>>,
}

/// What makes an event occur, besides `emit` and the host.
#[derive(Clone, Debug, PartialEq)]
pub enum EventSource {
    /// A detector body, run when an input changed.
    Detector(Block),
    /// `every 1h;`: a period in microseconds; `every 15min from 00:00;`
    /// aligns it to a time of day (microseconds since midnight).
    Every(i64, Option<i64>, Span),
    /// `at 09:00;`: a time of day in microseconds since midnight.
    At(i64, Span),
    /// `;`: raised only by `emit`, by the host or by a test.
    None,
}

/// A ScenarioBehaviour: `$Name(params) uses r { body } on suspend { … }`.
#[derive(Clone, Debug, PartialEq)]
pub struct BehaviourDecl {
    pub name: Ident,
    /// `$Go[8]`: its instance bound, as written, with its span.
    pub instances: Option<(i64, Span)>,
    pub params: Vec<Param>,
    pub uses: Vec<Ident>,
    pub body: Block,
    pub hooks: Vec<Hook>,
    pub span: Span,
    /// As [`GlobalDecl::id`], as the one behaviour id of the module.
    pub id: Cell<Option<BehId>>,
}

pub use rpl_bytecode::ids::{BehId, EventId, ExternId, FuncId, GlobalId, RuleId, SensorId};
pub use rpl_bytecode::module::HookKind;

/// `on suspend { … }`
#[derive(Clone, Debug, PartialEq)]
pub struct Hook {
    pub kind: HookKind,
    pub body: Block,
    pub span: Span,
}

/// An EventRule: `#(relations) @Event(bindings) when guard { body }`.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleDecl {
    pub relations: Vec<Relation>,
    /// `queue(64)`, `latest`, `drop`, `parallel(8)`: what happens to an
    /// occurrence that finds the rule live, in the order written.
    pub policies: Vec<Policy>,
    pub handler: Handler,
    pub span: Span,
    /// Its row in the analysis's rule table, once checked.
    pub id: Cell<Option<RuleId>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RelationKind {
    /// `<(E…)`: this rule is below the rules on E.
    Lower,
    /// `>(E…)`: this rule is above the rules on E.
    Higher,
    /// `>>(E…)`: above, and preempting their behaviours while live.
    Preempts,
}

impl RelationKind {
    pub fn symbol(self) -> &'static str {
        match self {
            RelationKind::Lower => "<",
            RelationKind::Higher => ">",
            RelationKind::Preempts => ">>",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Relation {
    pub kind: RelationKind,
    pub events: Vec<Ident>,
    pub span: Span,
}

/// One occurrence policy in a rule's header: a name and, for `queue` and
/// `parallel`, a count (semantics §2.4).
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub name: Ident,
    pub count: Option<(i64, Span)>,
    pub span: Span,
}

/// What a rule's header parentheses hold: relations and policies, mixed.
#[derive(Clone, Debug, PartialEq)]
pub enum RuleAttr {
    Relation(Relation),
    Policy(Policy),
}

/// `@Event(bindings) [when guard] { body }`: a rule's top handler or a nested
/// one.
#[derive(Clone, Debug, PartialEq)]
pub struct Handler {
    pub event: Ident,
    pub bindings: Vec<Ident>,
    pub guard: Option<Expr>,
    pub body: Block,
    pub span: Span,
    /// Its index in its rule's handler table (preorder), once checked.
    pub index: Cell<Option<u32>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub stmts: Vec<Stmt>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssignOp {
    Set,
    Add,
    Sub,
    Mul,
    Div,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BehaviourOp {
    Join,
    Suspend,
    Resume,
    Quit,
    /// Quit and join anew, in one operation.
    Restart,
}

impl BehaviourOp {
    pub fn name(self) -> &'static str {
        match self {
            BehaviourOp::Join => "join",
            BehaviourOp::Suspend => "suspend",
            BehaviourOp::Resume => "resume",
            BehaviourOp::Quit => "quit",
            BehaviourOp::Restart => "restart",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    Let {
        name: Ident,
        ty: Option<TypeExpr>,
        init: Expr,
        /// The local's number in its body, once checked.
        local: Cell<u32>,
    },
    /// `place op= value`: the place is a name, a field or an element of
    /// one (`x`, `p.x`, `route[i].x`).
    Assign {
        target: Expr,
        op: AssignOp,
        value: Expr,
    },
    Expr(Expr),
    /// `if c1 { } else if c2 { } … else { }`: the arms in order.
    If {
        arms: Vec<(Expr, Block)>,
        els: Option<Block>,
    },
    While {
        cond: Expr,
        body: Block,
    },
    Loop(Block),
    /// `for i in start..end`: `i` takes start, start+1, …, end-1.
    For {
        var: Ident,
        start: Expr,
        end: Expr,
        body: Block,
        /// The loop variable's local number, once checked.
        local: Cell<u32>,
    },
    /// `for x in xs`: `x` takes each element of a snapshot of `xs`;
    /// `for (i, x) in xs` gives its index too.
    ForEach {
        var: Ident,
        /// `i` of `for (i, x) in xs`, with its local number once checked.
        index: Option<(Ident, Cell<u32>)>,
        list: Expr,
        body: Block,
        /// The loop variable's local number, once checked.
        local: Cell<u32>,
    },
    /// `match e { A::B | A::C => { } _ => { } }`, exhaustive over an enum.
    Match {
        scrutinee: Expr,
        arms: Vec<MatchArm>,
    },
    Break,
    Continue,
    Return(Option<Expr>),
    Wait(Expr),
    /// `wait until c`, and for `wait until c or d` the statement run after
    /// each tick waited (the deadline's count of active time).
    WaitUntil(Expr, Option<Box<Stmt>>),
    Emit {
        event: Ident,
        args: Vec<Expr>,
        /// The event, once resolved.
        id: Cell<Option<EventId>>,
    },
    Fire(Vec<Expr>),
    When {
        cond: Expr,
        body: Block,
    },
    Op {
        op: BehaviourOp,
        behaviour: Ident,
        /// `$Go[k]`: the instance named, of an instanced behaviour.
        instance: Option<Expr>,
        args: Vec<Expr>,
        /// The behaviour, once resolved.
        id: Cell<Option<BehId>>,
    },
    Handler(Handler),
    /// Text the parser skipped after a syntax error.
    Error,
}

/// One arm of a `match`.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchArm {
    pub patterns: Vec<Pattern>,
    pub body: Block,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Pattern {
    /// `Mode::Idle`, with the variant's number once checked.
    Variant(Ident, Ident, Cell<u16>),
    /// `_`: every other variant.
    Wild(Span),
}

/// `name: value` in a record literal, with the field's position once
/// checked.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldInit {
    pub name: Ident,
    pub value: Expr,
    pub index: Cell<u8>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    Neg,
    Not,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryOp {
    Or,
    And,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Add,
    Sub,
    Mul,
    Div,
    Rem,
}

impl BinaryOp {
    pub fn symbol(self) -> &'static str {
        use BinaryOp::*;
        match self {
            Or => "||",
            And => "&&",
            Eq => "==",
            Ne => "!=",
            Lt => "<",
            Le => "<=",
            Gt => ">",
            Ge => ">=",
            Add => "+",
            Sub => "-",
            Mul => "*",
            Div => "/",
            Rem => "%",
        }
    }

    pub fn is_comparison(self) -> bool {
        use BinaryOp::*;
        matches!(self, Eq | Ne | Lt | Le | Gt | Ge)
    }
}

/// What a name in an expression refers to, filled in by name resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NameRef {
    #[default]
    Unresolved,
    /// A `let`, parameter, loop variable or binding, numbered per body.
    Local(u32),
    /// A `var` or `const`.
    Global(GlobalId),
    /// A sensor channel.
    Sensor(SensorId),
    /// A standard-library constant (`pi`), by index in `rpl_stdlib::CONSTANTS`.
    Builtin(u32),
}

/// A list's and a map's methods: the one table sema reads names from and
/// codegen reads the resolved method from. `insert` and `remove` of a map
/// resolve to `MapInsert` and `MapRemove` by the receiver's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ListMethod {
    /// `xs.len()`
    Len,
    /// `xs.push(v)`: changes the list.
    Push,
    /// `xs.pop()`: changes the list.
    Pop,
    /// `xs.insert(i, v)`: changes the list.
    Insert,
    /// `xs.remove(i)`: changes the list.
    Remove,
    /// `xs.swap_remove(i)`: changes the list.
    SwapRemove,
    /// `xs.clear()`: changes the list.
    Clear,
    /// `xs.contains(v)`
    Contains,
    /// `xs.index_of(v)`: the first index, or -1.
    IndexOf,
    /// `xs.min()`
    Min,
    /// `xs.max()`
    Max,
    /// `xs.sort()`: changes the list.
    Sort,
    /// `xs.sort_by_key(f)`: by the records' field `f`, by position once
    /// checked (0 until then); changes the list.
    SortByKey(u8),
    /// `xs.slice(i, j)`: a new list of `xs[i..j]`.
    Slice,
    /// `m.get(k)`: a map's value at `k`; faults if there is none.
    Get,
    /// `m.get_or(k, d)`: a map's value at `k`, or `d`.
    GetOr,
    /// `m.contains_key(k)`
    ContainsKey,
    /// `m.insert(k, v)` on a map (resolved from `insert` by the
    /// receiver's type): changes the map.
    MapInsert,
    /// `m.remove(k)` on a map: whether it had `k`; changes the map.
    MapRemove,
}

impl ListMethod {
    pub const ALL: [ListMethod; 17] = [
        ListMethod::Len,
        ListMethod::Push,
        ListMethod::Pop,
        ListMethod::Insert,
        ListMethod::Remove,
        ListMethod::SwapRemove,
        ListMethod::Clear,
        ListMethod::Contains,
        ListMethod::IndexOf,
        ListMethod::Min,
        ListMethod::Max,
        ListMethod::Sort,
        ListMethod::SortByKey(0),
        ListMethod::Slice,
        ListMethod::Get,
        ListMethod::GetOr,
        ListMethod::ContainsKey,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ListMethod::Len => "len",
            ListMethod::Push => "push",
            ListMethod::Pop => "pop",
            ListMethod::Insert => "insert",
            ListMethod::Remove => "remove",
            ListMethod::SwapRemove => "swap_remove",
            ListMethod::Clear => "clear",
            ListMethod::Contains => "contains",
            ListMethod::IndexOf => "index_of",
            ListMethod::Min => "min",
            ListMethod::Max => "max",
            ListMethod::Sort => "sort",
            ListMethod::SortByKey(_) => "sort_by_key",
            ListMethod::Slice => "slice",
            ListMethod::Get => "get",
            ListMethod::GetOr => "get_or",
            ListMethod::ContainsKey => "contains_key",
            ListMethod::MapInsert => "insert",
            ListMethod::MapRemove => "remove",
        }
    }

    /// How it is written, for messages: `push(v)`.
    pub fn usage(self) -> &'static str {
        match self {
            ListMethod::Len => "len()",
            ListMethod::Push => "push(v)",
            ListMethod::Pop => "pop()",
            ListMethod::Insert => "insert(i, v)",
            ListMethod::Remove => "remove(i)",
            ListMethod::SwapRemove => "swap_remove(i)",
            ListMethod::Clear => "clear()",
            ListMethod::Contains => "contains(v)",
            ListMethod::IndexOf => "index_of(v)",
            ListMethod::Min => "min()",
            ListMethod::Max => "max()",
            ListMethod::Sort => "sort()",
            ListMethod::SortByKey(_) => "sort_by_key(field)",
            ListMethod::Slice => "slice(i, j)",
            ListMethod::Get => "get(k)",
            ListMethod::GetOr => "get_or(k, default)",
            ListMethod::ContainsKey => "contains_key(k)",
            ListMethod::MapInsert => "insert(k, v)",
            ListMethod::MapRemove => "remove(k)",
        }
    }

    pub fn from_name(name: &str) -> Option<ListMethod> {
        ListMethod::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// What a call resolves to, filled in by name resolution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CallTarget {
    #[default]
    Unresolved,
    /// A script `fn`.
    Fn(FuncId),
    /// A host `extern fn`.
    Extern(ExternId),
    /// A standard-library native.
    Native(NativeId),
    /// `string(x)` of a record, list or enum: the `ToStr` instruction.
    ToText,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
    /// The type, once checked.
    pub ty: Cell<Type>,
    /// Height of this expression tree (a leaf is 1), bounded by the parser.
    pub depth: u32,
}

impl Expr {
    pub fn new(kind: ExprKind, span: Span) -> Expr {
        Expr {
            kind,
            span,
            ty: Cell::new(Type::Unit),
            depth: 1,
        }
    }

    /// The one sensor this `wait until` condition reads, when nothing
    /// else it reads can change while its behaviour waits: only that
    /// sensor, constants and locals (the waiting behaviour changes none),
    /// and no call or list method (a call may read the clock, a global or
    /// the host; `push` and `pop` change a list). Such a condition gives
    /// the same value until the sensor changes, so it waits on the sensor
    /// (`WaitSensor`) rather than re-running every tick.
    pub fn sole_sensor(&self) -> Option<SensorId> {
        fn walk(e: &Expr, seen: &mut Option<SensorId>) -> bool {
            match &e.kind {
                ExprKind::Name(_, r) => match r.get() {
                    NameRef::Sensor(s) if seen.is_none_or(|t| t == s) => {
                        *seen = Some(s);
                        true
                    }
                    NameRef::Local(_) | NameRef::Builtin(_) => true,
                    NameRef::Sensor(_) | NameRef::Global(_) | NameRef::Unresolved => false,
                },
                ExprKind::Call(..)
                | ExprKind::Method(..)
                | ExprKind::Within { .. }
                | ExprKind::Error => false,
                _ => {
                    let mut ok = true;
                    e.for_each_child(&mut |c| ok = ok && walk(c, seen));
                    ok
                }
            }
        }
        let mut seen = None;
        if walk(self, &mut seen) {
            seen
        } else {
            None
        }
    }

    /// Calls `f` on each direct subexpression, in source order: the one
    /// home of the tree's shape for passes that walk every expression.
    pub fn for_each_child<'e>(&'e self, f: &mut dyn FnMut(&'e Expr)) {
        match &self.kind {
            ExprKind::Int(_)
            | ExprKind::Float(_)
            | ExprKind::Bool(_)
            | ExprKind::Str(_)
            | ExprKind::Duration(_)
            | ExprKind::TimeOfDay(_)
            | ExprKind::Name(..)
            | ExprKind::Variant(..)
            | ExprKind::EmptyMap
            | ExprKind::Error => {}
            ExprKind::Call(_, args, _) | ExprKind::List(args) => args.iter().for_each(f),
            ExprKind::Unary(_, a) | ExprKind::Field(a, ..) => f(a),
            ExprKind::Binary(_, a, b) | ExprKind::Index(a, b) => {
                f(a);
                f(b);
            }
            ExprKind::Record(_, fields) => fields.iter().for_each(|x| f(&x.value)),
            ExprKind::Method(recv, _, args, _) => {
                f(recv);
                args.iter().for_each(f);
            }
            ExprKind::Within {
                call,
                deadline,
                fallback,
            } => {
                f(call);
                f(deadline);
                if let Some(x) = fallback {
                    f(x);
                }
            }
        }
    }
}

impl Stmt {
    /// Calls `f` on each expression this statement holds itself and on
    /// each block nested in it, in source order. A nested handler's guard
    /// and body are not this statement's: they compile to a function of
    /// their own.
    pub fn for_each_part<'s>(&'s self, f: &mut dyn FnMut(Part<'s>)) {
        use Part::{Block as B, Expr as E};
        match &self.kind {
            StmtKind::Let { init: e, .. }
            | StmtKind::Expr(e)
            | StmtKind::Wait(e)
            | StmtKind::WaitUntil(e, None) => f(E(e)),
            StmtKind::WaitUntil(e, Some(each)) => {
                f(E(e));
                each.for_each_part(f);
            }
            StmtKind::Assign { target, value, .. } => {
                f(E(target));
                f(E(value));
            }
            StmtKind::If { arms, els } => {
                for (c, b) in arms {
                    f(E(c));
                    f(B(b));
                }
                if let Some(b) = els {
                    f(B(b));
                }
            }
            StmtKind::While { cond: e, body } | StmtKind::When { cond: e, body } => {
                f(E(e));
                f(B(body));
            }
            StmtKind::Loop(body) => f(B(body)),
            StmtKind::For {
                start, end, body, ..
            } => {
                f(E(start));
                f(E(end));
                f(B(body));
            }
            StmtKind::ForEach { list, body, .. } => {
                f(E(list));
                f(B(body));
            }
            StmtKind::Match { scrutinee, arms } => {
                f(E(scrutinee));
                for a in arms {
                    f(B(&a.body));
                }
            }
            StmtKind::Return(e) => {
                if let Some(e) = e {
                    f(E(e));
                }
            }
            StmtKind::Emit { args, .. } | StmtKind::Fire(args) => args.iter().for_each(|e| f(E(e))),
            StmtKind::Op { args, instance, .. } => {
                args.iter().chain(instance).for_each(|e| f(E(e)))
            }
            StmtKind::Break | StmtKind::Continue | StmtKind::Handler(_) | StmtKind::Error => {}
        }
    }
}

/// A part of a statement ([`Stmt::for_each_part`]).
#[derive(Clone, Copy, Debug)]
pub enum Part<'s> {
    Expr(&'s Expr),
    Block(&'s Block),
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    /// Microseconds.
    Duration(i64),
    /// Microseconds since midnight; has type `duration`.
    TimeOfDay(i64),
    Name(Ident, Cell<NameRef>),
    Call(Ident, Vec<Expr>, Cell<CallTarget>),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    /// `Pose { x: 1.0, y: 2.0 }`.
    Record(Ident, Vec<FieldInit>),
    /// `Mode::Idle`, with the variant's number once checked.
    Variant(Ident, Ident, Cell<u16>),
    /// `[a, b, c]`: its type (and capacity) comes from where it goes.
    List(Vec<Expr>),
    /// `{}`: an empty map, its type from where it goes.
    EmptyMap,
    /// `e.name`, with the field's position once checked.
    Field(Box<Expr>, Ident, Cell<u8>),
    /// `e[i]`.
    Index(Box<Expr>, Box<Expr>),
    /// `e.len()`, `e.push(v)`, `e.pop()`, with the method once checked.
    Method(Box<Expr>, Ident, Vec<Expr>, Cell<Option<ListMethod>>),
    /// `call within d [else v]`: an async call with a deadline.
    Within {
        call: Box<Expr>,
        deadline: Box<Expr>,
        fallback: Option<Box<Expr>>,
    },
    /// Text the parser could not read as an expression.
    Error,
}
