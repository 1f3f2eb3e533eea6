//! The layout the syntax tree asks for: where a line must break, where
//! two lines join, and the spacing of operators, which only the tree can
//! tell apart (`a - b` is binary, `-b` unary).
//!
//! The result is a [`Plan`]: for the white space before some tokens, what
//! it must be. [`Plan::apply`] rewrites those gaps and nothing else; the
//! line layout (`lines.rs`) then indents and tidies the rest. A gap that
//! holds a comment is never touched, so comments stay where they are.

use crate::ast::*;
use crate::lexer::{tokenize, Token};
use crate::span::Span;
use std::collections::BTreeMap;

/// What the white space before a token must be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Gap {
    /// A line break (kept if the author wrote one or more).
    Break,
    /// One space on this line (a gap with a line break is kept).
    Space,
    /// Nothing: the tokens touch (a gap with a line break is kept).
    Touch,
    /// One space, even where the author broke the line (`} else`).
    Join,
}

/// The gaps the tree decides, by the index of the token after them.
pub(super) struct Plan<'s> {
    source: &'s str,
    tokens: Vec<(usize, Token, usize)>,
    gaps: BTreeMap<usize, Gap>,
}

impl<'s> Plan<'s> {
    /// The plan for `source`, whose `tokens` and tree are given.
    pub(super) fn new(
        source: &'s str,
        tokens: Vec<(usize, Token, usize)>,
        program: &Program,
    ) -> Plan<'s> {
        let mut p = Plan {
            source,
            tokens,
            gaps: BTreeMap::new(),
        };
        for item in &program.items {
            p.item(item);
        }
        p.sigils();
        p
    }

    /// `source` with the planned gaps.
    pub(super) fn apply(&self) -> String {
        let mut out = String::with_capacity(self.source.len() + self.source.len() / 8);
        let mut at = 0;
        for (i, (l, _, r)) in self.tokens.iter().enumerate() {
            let gap = &self.source[at..*l];
            match self.gaps.get(&i) {
                Some(&g) if i > 0 && self.may_rewrite(i, gap, g) => out.push_str(match g {
                    Gap::Break => "\n",
                    Gap::Space | Gap::Join => " ",
                    Gap::Touch => "",
                }),
                _ => out.push_str(gap),
            }
            out.push_str(&self.source[*l..*r]);
            at = *r;
        }
        out.push_str(&self.source[at..]);
        out
    }

    /// Whether the gap before token `i` may become `g`: never over a
    /// comment, a line break stays unless joining, and tokens are made to
    /// touch only where they still lex as the same two.
    fn may_rewrite(&self, i: usize, gap: &str, g: Gap) -> bool {
        if !gap.trim().is_empty() {
            return false; // a comment
        }
        let broken = gap.contains('\n');
        match g {
            Gap::Break => !broken,
            Gap::Join => true,
            Gap::Space => !broken,
            Gap::Touch => {
                if broken {
                    return false;
                }
                let (a, b) = (&self.tokens[i - 1], &self.tokens[i]);
                let joined = format!("{}{}", &self.source[a.0..a.2], &self.source[b.0..b.2]);
                let (t, e) = tokenize(&joined);
                e.is_empty() && t.len() == 2 && t[0].1 == a.1 && t[1].1 == b.1
            }
        }
    }

    // ------------------------------------------------------------ tokens

    /// The token that starts at byte `at`.
    fn starting(&self, at: u32) -> Option<usize> {
        let at = at as usize;
        let i = self.tokens.partition_point(|t| t.0 < at);
        (self.tokens.get(i)?.0 == at).then_some(i)
    }

    /// The token that ends at byte `at`.
    fn ending(&self, at: u32) -> Option<usize> {
        let at = at as usize;
        let i = self.tokens.partition_point(|t| t.2 < at);
        (self.tokens.get(i)?.2 == at).then_some(i)
    }

    /// Asks for `g` before token `i`; a line break wins over spacing.
    fn set(&mut self, i: usize, g: Gap) {
        let e = self.gaps.entry(i).or_insert(g);
        if g == Gap::Break || *e != Gap::Break {
            *e = g;
        }
    }

    fn break_before(&mut self, span: Span) {
        if let Some(i) = self.starting(span.start) {
            self.set(i, Gap::Break);
        }
    }

    /// A sigil touches what it marks: `$ CheckTrash` is `$CheckTrash`,
    /// `# @Go` is `#@Go`.
    fn sigils(&mut self) {
        for i in 1..self.tokens.len() {
            let touch = matches!(
                (&self.tokens[i - 1].1, &self.tokens[i].1),
                (Token::At | Token::Dollar, Token::Ident(_))
                    | (Token::Hash, Token::At | Token::LParen)
            );
            let (l, _, r) = &self.tokens[i - 1];
            let after_word =
                self.source[*l..*r].ends_with(|c: char| c.is_alphanumeric() || c == '_');
            if touch {
                self.set(i, Gap::Touch);
            } else if after_word && matches!(self.tokens[i].1, Token::At | Token::Dollar) {
                self.set(i, Gap::Space); // `join $A`, `quit $A`
            }
        }
    }

    // ------------------------------------------------------------ the tree

    fn item(&mut self, item: &Item) {
        let span = match item {
            Item::Import(d) => d.span,
            Item::Type(d) => d.span,
            Item::Enum(d) => d.span,
            Item::Sensor(d) => d.span,
            Item::Extern(d) => d.span,
            Item::Resource(d) => d.span,
            Item::Global(d) => {
                self.expr(&d.init);
                d.span
            }
            Item::Fn(d) => {
                self.block(&d.body);
                d.span
            }
            Item::Event(d) => {
                if let EventSource::Detector(b) = &d.source {
                    self.block(b);
                }
                d.span
            }
            Item::Behaviour(d) => {
                self.block(&d.body);
                for h in &d.hooks {
                    self.block(&h.body);
                }
                d.span
            }
            Item::Rule(d) => {
                // `#(<(A) >(B))`: a relation touches its list.
                for r in &d.relations {
                    if let Some(i) = self.starting(r.span.start) {
                        if matches!(self.tokens.get(i + 1), Some((_, Token::LParen, _))) {
                            self.set(i + 1, Gap::Touch);
                        }
                    }
                }
                self.handler(&d.handler);
                d.span
            }
            Item::Error(s) => *s,
        };
        // Every declaration starts a line.
        self.break_before(span);
    }

    fn handler(&mut self, h: &Handler) {
        if let Some(g) = &h.guard {
            self.expr(g);
        }
        self.block(&h.body);
    }

    /// Lays out a `{ … }` block.
    ///
    /// A block stays on one line only where the author wrote it so and no
    /// statement in it holds a block of its own (`@F { suspend $A; join
    /// $B; }`, the paper's style); otherwise each statement starts a line
    /// and the `}` has a line of its own.
    fn block(&mut self, b: &Block) {
        for s in &b.stmts {
            self.stmt(s);
        }
        if self.spans_lines(b) {
            self.break_block(b);
        }
    }

    /// The tokens of block `b`'s `{` and `}` (`None` for a block the
    /// parser made up for a lowering).
    fn braces(&self, b: &Block) -> Option<(usize, usize)> {
        let (open, close) = (self.starting(b.span.start)?, self.ending(b.span.end)?);
        (self.tokens[open].1 == Token::LBrace && self.tokens[close].1 == Token::RBrace)
            .then_some((open, close))
    }

    /// Whether block `b` must span lines: the author broke it, or it
    /// holds a block.
    fn spans_lines(&self, b: &Block) -> bool {
        let Some((open, close)) = self.braces(b) else {
            return false;
        };
        let written = self.source[self.tokens[open].2..self.tokens[close].0].contains('\n');
        written || b.stmts.iter().any(holds_block)
    }

    /// Each statement of `b` on a line, and its `}` on its own.
    fn break_block(&mut self, b: &Block) {
        let Some((_, close)) = self.braces(b) else {
            return;
        };
        for s in &b.stmts {
            self.break_before(s.span);
        }
        self.set(close, Gap::Break);
    }

    /// Lays out a statement's blocks and expressions.
    fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Let { init, .. } => self.expr(init),
            StmtKind::Assign { target, value, .. } => {
                self.expr(target);
                self.expr(value);
            }
            StmtKind::Expr(e)
            | StmtKind::Wait(e)
            | StmtKind::WaitUntil(e, _)
            | StmtKind::Return(Some(e)) => self.expr(e),
            StmtKind::If { arms, els } => {
                // One arm on several lines puts every arm on lines.
                let blocks: Vec<&Block> = arms.iter().map(|a| &a.1).chain(els).collect();
                let broken = blocks.iter().any(|b| self.spans_lines(b));
                for (cond, body) in arms {
                    self.expr(cond);
                    self.join_else(body.span);
                }
                for b in blocks {
                    self.block(b);
                    if broken {
                        self.break_block(b);
                    }
                }
            }
            StmtKind::While { cond, body } | StmtKind::When { cond, body } => {
                self.expr(cond);
                self.block(body);
            }
            StmtKind::Loop(body) => self.block(body),
            StmtKind::For {
                start, end, body, ..
            } => {
                self.expr(start);
                self.expr(end);
                self.block(body);
            }
            StmtKind::ForEach { list, body, .. } => {
                self.expr(list);
                self.block(body);
            }
            StmtKind::Match { scrutinee, arms } => {
                self.expr(scrutinee);
                self.match_arms(s.span, arms);
            }
            StmtKind::Emit { args, .. } | StmtKind::Fire(args) => {
                for a in args {
                    self.expr(a);
                }
            }
            StmtKind::Op { args, instance, .. } => {
                for a in args.iter().chain(instance) {
                    self.expr(a);
                }
            }
            StmtKind::Handler(h) => self.handler(h),
            StmtKind::Break | StmtKind::Continue | StmtKind::Return(None) | StmtKind::Error => {}
        }
    }

    /// `}` and the `else` after it share a line.
    fn join_else(&mut self, block: Span) {
        if let Some(close) = self.ending(block.end) {
            if matches!(self.tokens.get(close + 1), Some((_, Token::Else, _))) {
                self.set(close + 1, Gap::Join);
            }
        }
    }

    /// A `match` is laid out as a block whose statements are its arms.
    fn match_arms(&mut self, span: Span, arms: &[MatchArm]) {
        for a in arms {
            self.block(&a.body);
        }
        let (Some(first), Some(close)) = (
            arms.first().and_then(|a| self.starting(a.span.start)),
            self.ending(span.end),
        ) else {
            return;
        };
        if self.tokens[close].1 != Token::RBrace || first == 0 {
            return;
        }
        let written_broken =
            self.source[self.tokens[first - 1].2..self.tokens[close].0].contains('\n');
        if written_broken || arms.iter().any(|a| a.body.stmts.iter().any(holds_block)) {
            for a in arms {
                self.break_before(a.span);
            }
            self.set(close, Gap::Break);
        }
    }

    fn expr(&mut self, e: &Expr) {
        if let ExprKind::Unary(..) = &e.kind {
            if let Some(i) = self.starting(e.span.start) {
                if matches!(self.tokens[i].1, Token::Minus | Token::Bang) {
                    self.set(i + 1, Gap::Touch);
                }
            }
        }
        e.for_each_child(&mut |c| self.expr(c));
        if let ExprKind::Binary(op, a, b) = &e.kind {
            if let Some(i) = self.operator(*op, a.span, b.span) {
                self.set(i, Gap::Space);
                self.set(i + 1, Gap::Space);
            }
        }
    }

    /// The token of a binary operator between its operands: the first
    /// after the left one's closing parentheses, if it is that operator's
    /// (a node the parser made up for a lowering has none).
    fn operator(&self, op: BinaryOp, lhs: Span, rhs: Span) -> Option<usize> {
        let mut i = self.ending(lhs.end)? + 1;
        while matches!(self.tokens.get(i), Some((_, Token::RParen, _))) {
            i += 1;
        }
        let (l, t, _) = self.tokens.get(i)?;
        let want = match op {
            BinaryOp::Or => Token::OrOr,
            BinaryOp::And => Token::AndAnd,
            BinaryOp::Eq => Token::EqEq,
            BinaryOp::Ne => Token::NotEq,
            BinaryOp::Lt => Token::Lt,
            BinaryOp::Le => Token::Le,
            BinaryOp::Gt => Token::Gt,
            BinaryOp::Ge => Token::Ge,
            BinaryOp::Add => Token::Plus,
            BinaryOp::Sub => Token::Minus,
            BinaryOp::Mul => Token::Star,
            BinaryOp::Div => Token::Slash,
            BinaryOp::Rem => Token::Percent,
        };
        (*t == want && *l < rhs.start as usize).then_some(i)
    }
}

/// Whether a statement holds a block (so the block around it spans lines).
fn holds_block(s: &Stmt) -> bool {
    matches!(
        s.kind,
        StmtKind::If { .. }
            | StmtKind::While { .. }
            | StmtKind::Loop(_)
            | StmtKind::For { .. }
            | StmtKind::ForEach { .. }
            | StmtKind::Match { .. }
            | StmtKind::When { .. }
            | StmtKind::Handler(_)
    )
}
