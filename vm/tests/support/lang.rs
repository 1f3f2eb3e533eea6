//! The generated language shared by the differential proptest
//! (`vm/tests/vm/generated.rs`) and the `differential` fuzz target: its tree,
//! its RPL source, and a reference evaluator written from
//! `spec/semantics.md`, independent of the compiler and the VM.
//!
//! The reference gives the value, or the whole fault message the VM must
//! give (`integer overflow in `main` at line 7`): the kind, the function
//! and the source line, since every statement is one line of the program.
#![allow(dead_code)]

#[derive(Debug, Clone)]
pub enum E {
    A,
    B,
    Var(u8),
    /// Past 16 bits a literal is a pool constant (`LoadK`), which a loop
    /// keeps in a register.
    Lit(i32),
    Bin(&'static str, Box<E>, Box<E>),
    Call(Box<E>),
}

/// A condition: comparisons of `e % 4` with a constant under `&&`, `||`
/// and `!`, which the code generator lowers to jumps (short-circuit: the
/// right operand runs, and may fault, only when it decides).
#[derive(Debug, Clone)]
pub enum C {
    Cmp(E, Cmp, i8),
    And(Box<C>, Box<C>),
    Or(Box<C>, Box<C>),
    Not(Box<C>),
    Const(bool),
}

pub fn show_cond(c: &C) -> String {
    match c {
        C::Cmp(e, cmp, k) => format!(
            "(({}) % 4 {} {})",
            show(e),
            cmp.symbol(),
            int_lit((*k).into())
        ),
        C::And(a, b) => format!("({} && {})", show_cond(a), show_cond(b)),
        C::Or(a, b) => format!("({} || {})", show_cond(a), show_cond(b)),
        C::Not(a) => format!("!{}", show_cond(a)),
        C::Const(b) => format!("{b}"),
    }
}

/// The factors a `S::Float` statement may scale by: the last two take
/// large values past the range of `int`, so `int(...)` can fault.
pub const SCALES: [&str; 3] = ["0.5", "4.0", "1e15"];

#[derive(Debug, Clone)]
pub enum S {
    Set(u8, E),
    If(E, E, u8, E),
    Loop(u8, u8, E),
    /// `v = int(floor(float(e) * SCALES[k] + 0.25))`.
    Float(u8, u8, E),
    /// A record `R { p: e1, q: e2 }`, a copy changed (value semantics), a
    /// field written, an equality: `v` from the fields.
    Rec(u8, E, E),
    /// A list `[e1, e2]` of `[int; 4]`, a push, an index `e3 % 4` (out of
    /// range when negative or 3), a pop: `v = xs[k] + xs.pop()`.
    List(u8, E, E, E),
    /// `match mode(e)` over the enum `M { X, Y, Z }`, one arm per kind of
    /// pattern: a variant, two variants, `_`.
    Match(u8, E),
    /// `if e % 4 == k { v = e2; } else { v += 1; }` (or another compare):
    /// a compare with a constant, which the code generator fuses with its
    /// branch where it is small (`JmpNeImm`, `JmpEqImm`, `JmpGeImm`,
    /// `JmpLeImm`).
    IfK(E, i8, Cmp, u8, E),
    /// `S::Float` in a loop of `n` passes, on `e + i`: its float constants
    /// are loaded once, before the loop.
    FloatLoop(u8, u8, u8, E),
    /// `for i in 0..n { if v % 3 == 0 { v = e + i; } else { v += 1; } }`:
    /// the `then` arm's jump to the loop's step becomes the step
    /// (`codegen/step.rs`).
    LoopIf(u8, u8, E),
    /// `f += float(e + i) * SCALES[k]` over `n` passes from 0.5, then
    /// `v = int(floor(f))`: a multiply-accumulate (`MulAddF`).
    FloatAcc(u8, u8, u8, E),
    /// `let c = e % 8;` then `if c == k0 { v += 1; } else if c == k1 { v -=
    /// 3; } else if c == k2 { v *= 2; } else if c == k3 { v = 11; }`, and
    /// `else { v = c; }` when the flag is set: close constants make a jump
    /// table (`Switch`), duplicates keep the first arm, far ones stay tests.
    Chain(u8, [i8; 4], bool, E),
    /// `if c { v = e; } else { v += 1; }` on a compound condition.
    IfC(C, u8, E),
    /// `let n = 0; while n < 6 && c { v += 1; n += 1; }`: the condition
    /// as the loop's test at its bottom (jumps back when it holds).
    WhileC(u8, C),
    /// `if e % 2 == 0 { <inner> } else { v = 9; }`, the inner statement an
    /// if-chain on `v` (k0: `v += 1`, k1: `v -= 1`, k2: nothing) or, with
    /// the flag, `match mode(v) { X => v -= 1, Y => v += 2, Z => {} }`:
    /// an arm that ends in a nested statement whose last arm is empty must
    /// still jump past the `else`.
    Nest(u8, E, [i8; 3], bool),
}

/// A comparison operator.
#[derive(Debug, Clone, Copy)]
pub enum Cmp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl Cmp {
    pub const ALL: [Cmp; 6] = [Cmp::Eq, Cmp::Ne, Cmp::Lt, Cmp::Le, Cmp::Gt, Cmp::Ge];

    pub fn symbol(self) -> &'static str {
        match self {
            Cmp::Eq => "==",
            Cmp::Ne => "!=",
            Cmp::Lt => "<",
            Cmp::Le => "<=",
            Cmp::Gt => ">",
            Cmp::Ge => ">=",
        }
    }

    pub fn holds(self, l: i64, r: i64) -> bool {
        match self {
            Cmp::Eq => l == r,
            Cmp::Ne => l != r,
            Cmp::Lt => l < r,
            Cmp::Le => l <= r,
            Cmp::Gt => l > r,
            Cmp::Ge => l >= r,
        }
    }
}

/// How `a` and `b` are written: as the parameters (computed at run time)
/// or as these constants (so the compiler folds what it can).
#[derive(Debug, Clone, Copy)]
pub enum Args {
    Params,
    Consts(i64, i64),
}

fn int_lit(x: i64) -> String {
    if x == i64::MIN {
        "(-9223372036854775807 - 1)".into()
    } else if x < 0 {
        format!("(-{})", x.unsigned_abs())
    } else {
        format!("{x}")
    }
}

pub fn show_with(e: &E, args: Args) -> String {
    match (e, args) {
        (E::A, Args::Params) => "a".into(),
        (E::B, Args::Params) => "b".into(),
        (E::A, Args::Consts(a, _)) => int_lit(a),
        (E::B, Args::Consts(_, b)) => int_lit(b),
        (E::Var(i), _) => format!("v{i}"),
        (E::Lit(n), _) => format!("({n})"),
        (E::Bin(op, a, b), _) => format!("({} {op} {})", show_with(a, args), show_with(b, args)),
        (E::Call(a), _) => format!("helper({})", show_with(a, args)),
    }
}

pub fn show(e: &E) -> String {
    show_with(e, Args::Params)
}

/// The line of the first body statement: helper, `fn main`, three `let`s.
pub const FIRST_LINE: u32 = 6;

pub fn program(body: &[S], ret: &E) -> String {
    program_with(body, ret, Args::Params)
}

pub fn program_with(body: &[S], ret: &E, args: Args) -> String {
    let (a, b) = match args {
        Args::Params => ("a".to_owned(), "b".to_owned()),
        Args::Consts(a, b) => (int_lit(a), int_lit(b)),
    };
    let mut s = format!(
        "fn helper(x: int) -> int {{ if x > 1000 {{ return x / 7; }} return x * 3 - 1; }} \
         type R = {{ p: int, q: int }}; enum M {{ X, Y, Z }} \
         fn mode(x: int) -> M {{ if x < 0 {{ return M::X; }} if x < 100 {{ return M::Y; }} return M::Z; }}\n\
         fn main(a: int, b: int) -> int {{\n  let v0 = 1;\n  let v1 = {a};\n  let v2 = {b};\n"
    );
    let show = |e: &E| show_with(e, args);
    for st in body {
        match st {
            S::Set(v, e) => s += &format!("  v{v} = {};\n", show(e)),
            S::If(a, b, v, e) => {
                s += &format!(
                    "  if {} < {} {{ v{v} = {}; }} else {{ v{v} += 1; }}\n",
                    show(a),
                    show(b),
                    show(e)
                )
            }
            S::Loop(v, n, e) => {
                s += &format!(
                    "  for i in 0..{n} {{ v{v} = {} + i; if v{v} > 100000 {{ break; }} }}\n",
                    show(e)
                )
            }
            S::Float(v, k, e) => {
                s += &format!(
                    "  let f{v} = float({}) * {} + 0.25; v{v} = int(floor(f{v}));\n",
                    show(e),
                    SCALES[*k as usize % SCALES.len()]
                )
            }
            S::Rec(v, a, b) => {
                s += &format!(
                    "  if true {{ let r = R {{ q: {}, p: {} }}; let c = r; c.p = c.p + 1; if c == r {{ v{v} = 0; }} else {{ v{v} = r.q - c.p * 2; }} }}\n",
                    show(b),
                    show(a)
                )
            }
            S::List(v, a, b, k) => {
                s += &format!(
                    "  if true {{ let xs: [int; 4] = [{}, {}]; xs.push(v{v}); let k = {} % 4; v{v} = xs[k] + xs.pop(); }}\n",
                    show(a),
                    show(b),
                    show(k)
                )
            }
            S::Match(v, e) => {
                s += &format!(
                    "  match mode({}) {{ M::X => {{ v{v} = v{v} - 1; }} M::Y | M::Z => {{ if mode(v{v}) == M::Z {{ v{v} = v{v} * 2; }} }} _ => {{ v{v} = 7; }} }}\n",
                    show(e)
                )
            }
            S::IfK(a, k, cmp, v, e) => {
                s += &format!(
                    "  if ({}) % 4 {} {} {{ v{v} = {}; }} else {{ v{v} += 1; }}\n",
                    show(a),
                    cmp.symbol(),
                    int_lit((*k).into()),
                    show(e)
                )
            }
            S::FloatAcc(v, k, n, e) => {
                s += &format!(
                    "  if true {{ let f = 0.5; for i in 0..{n} {{ f += float({} + i) * {}; }} v{v} = int(floor(f)); }}\n",
                    show(e),
                    SCALES[*k as usize % SCALES.len()]
                )
            }
            S::Nest(v, e, k, true) => {
                let _ = k;
                s += &format!(
                    "  if ({}) % 2 == 0 {{ match mode(v{v}) {{ M::X => {{ v{v} -= 1; }} M::Y => {{ v{v} += 2; }} M::Z => {{ }} }} }} else {{ v{v} = 9; }}\n",
                    show(e)
                )
            }
            S::Nest(v, e, k, false) => {
                let k = k.map(|k| int_lit(k.into()));
                s += &format!(
                    "  if ({}) % 2 == 0 {{ if v{v} == {} {{ v{v} += 1; }} else if v{v} == {} {{ v{v} -= 1; }} else if v{v} == {} {{ }} }} else {{ v{v} = 9; }}\n",
                    show(e),
                    k[0],
                    k[1],
                    k[2]
                )
            }
            S::IfC(c, v, e) => {
                s += &format!(
                    "  if {} {{ v{v} = {}; }} else {{ v{v} += 1; }}\n",
                    show_cond(c),
                    show(e)
                )
            }
            S::WhileC(v, c) => {
                s += &format!(
                    "  if true {{ let n = 0; while n < 6 && {} {{ v{v} += 1; n += 1; }} }}\n",
                    show_cond(c)
                )
            }
            S::Chain(v, k, els, e) => {
                let k = k.map(|k| int_lit(k.into()));
                s += &format!(
                    "  if true {{ let c = ({}) % 8; if c == {} {{ v{v} += 1; }} else if {} == c {{ v{v} -= 3; }} else if c == {} {{ v{v} *= 2; }} else if c == {} {{ v{v} = 11; }}{} }}\n",
                    show(e),
                    k[0],
                    k[1],
                    k[2],
                    k[3],
                    if *els { format!(" else {{ v{v} = c; }}") } else { String::new() }
                )
            }
            S::LoopIf(v, n, e) => {
                s += &format!(
                    "  for i in 0..{n} {{ if v{v} % 3 == 0 {{ v{v} = {} + i; }} else {{ v{v} += 1; }} }}\n",
                    show(e)
                )
            }
            S::FloatLoop(v, k, n, e) => {
                s += &format!(
                    "  for i in 0..{n} {{ let f{v} = float({} + i) * {} + 0.25; v{v} = int(floor(f{v})); }}\n",
                    show(e),
                    SCALES[*k as usize % SCALES.len()]
                )
            }
        }
    }
    s += &format!("  return {};\n}}\n", show(ret));
    s
}

/// What the reference evaluator says a program does.
#[derive(Debug, PartialEq)]
pub enum RefResult {
    Value(i64),
    /// The fault's message, as `Fault`'s `Display` writes it.
    Fault(String),
}

/// A fault's kind, as `FaultKind`'s `Display` writes it, and where.
#[derive(Debug)]
pub struct RefFault {
    pub kind: String,
    pub in_helper: bool,
}

pub type Ev<T> = Result<T, RefFault>;

fn overflow() -> RefFault {
    RefFault {
        kind: "integer overflow".into(),
        in_helper: false,
    }
}

fn div0() -> RefFault {
    RefFault {
        kind: "division by zero".into(),
        in_helper: false,
    }
}

/// A reference evaluator for the generated language, written from
/// `spec/semantics.md` (checked 64-bit integers, left-to-right evaluation,
/// `i64::MIN % -1 == 0`), independent of the compiler and the VM.
pub struct Reference {
    pub a: i64,
    pub b: i64,
    pub v: [i64; 3],
}

impl Reference {
    fn helper(x: i64) -> Ev<i64> {
        if x > 1000 {
            Ok(x / 7)
        } else {
            x.checked_mul(3)
                .and_then(|y| y.checked_sub(1))
                .ok_or(RefFault {
                    kind: "integer overflow".into(),
                    in_helper: true,
                })
        }
    }

    /// `c`, short-circuit: the right operand of `&&` and `||` only when
    /// the left does not decide.
    fn cond(&self, c: &C) -> Ev<bool> {
        Ok(match c {
            C::Cmp(e, cmp, k) => cmp.holds(self.eval(e)? % 4, i64::from(*k)),
            C::And(a, b) => self.cond(a)? && self.cond(b)?,
            C::Or(a, b) => self.cond(a)? || self.cond(b)?,
            C::Not(a) => !self.cond(a)?,
            C::Const(b) => *b,
        })
    }

    fn eval(&self, e: &E) -> Ev<i64> {
        Ok(match e {
            E::A => self.a,
            E::B => self.b,
            E::Var(i) => self.v[*i as usize],
            E::Lit(n) => *n as i64,
            E::Call(x) => Self::helper(self.eval(x)?)?,
            E::Bin(op, x, y) => {
                let (l, r) = (self.eval(x)?, self.eval(y)?);
                match *op {
                    "+" => l.checked_add(r).ok_or_else(overflow)?,
                    "-" => l.checked_sub(r).ok_or_else(overflow)?,
                    "*" => l.checked_mul(r).ok_or_else(overflow)?,
                    "/" if r == 0 => return Err(div0()),
                    "/" => l.checked_div(r).ok_or_else(overflow)?,
                    "%" if r == 0 => return Err(div0()),
                    _ => l.wrapping_rem(r),
                }
            }
        })
    }

    fn stmt(&mut self, st: &S) -> Ev<()> {
        match st {
            S::Set(v, e) => self.v[*v as usize] = self.eval(e)?,
            S::IfK(a, k, cmp, v, e) => {
                let r = self.eval(a)? % 4;
                if cmp.holds(r, i64::from(*k)) {
                    self.v[*v as usize] = self.eval(e)?;
                } else {
                    self.v[*v as usize] =
                        self.v[*v as usize].checked_add(1).ok_or_else(overflow)?;
                }
            }
            S::If(a, b, v, e) => {
                if self.eval(a)? < self.eval(b)? {
                    self.v[*v as usize] = self.eval(e)?;
                } else {
                    self.v[*v as usize] =
                        self.v[*v as usize].checked_add(1).ok_or_else(overflow)?;
                }
            }
            S::Loop(v, n, e) => {
                for i in 0..*n as i64 {
                    self.v[*v as usize] = self.eval(e)?.checked_add(i).ok_or_else(overflow)?;
                    if self.v[*v as usize] > 100_000 {
                        break;
                    }
                }
            }
            S::Float(v, k, e) => {
                let x = self.eval(e)?;
                self.v[*v as usize] = scaled(x, *k)?;
            }
            S::FloatAcc(v, k, n, e) => {
                let scale: f64 = SCALES[*k as usize % SCALES.len()].parse().expect("scale");
                let mut f = 0.5f64;
                for i in 0..i64::from(*n) {
                    let x = self.eval(e)?.checked_add(i).ok_or_else(overflow)?;
                    f += x as f64 * scale;
                }
                self.v[*v as usize] = to_int(f.floor())?;
            }
            S::Nest(v, e, k, is_match) => {
                if self.eval(e)? % 2 != 0 {
                    self.v[*v as usize] = 9;
                } else {
                    let x = self.v[*v as usize];
                    let arm = if *is_match {
                        // mode(x): X below 0, Y below 100, Z from 100.
                        if x < 0 {
                            Some(1)
                        } else if x < 100 {
                            Some(0)
                        } else {
                            None
                        }
                    } else {
                        k.iter().position(|&k| i64::from(k) == x).filter(|&a| a < 2)
                    };
                    self.v[*v as usize] = match arm {
                        Some(0) if *is_match => x.checked_add(2).ok_or_else(overflow)?,
                        Some(0) => x.checked_add(1).ok_or_else(overflow)?,
                        Some(_) => x.checked_sub(1).ok_or_else(overflow)?,
                        None => x,
                    };
                }
            }
            S::IfC(c, v, e) => {
                self.v[*v as usize] = if self.cond(c)? {
                    self.eval(e)?
                } else {
                    self.v[*v as usize].checked_add(1).ok_or_else(overflow)?
                };
            }
            S::WhileC(v, c) => {
                let mut n = 0;
                while n < 6 && self.cond(c)? {
                    self.v[*v as usize] =
                        self.v[*v as usize].checked_add(1).ok_or_else(overflow)?;
                    n += 1;
                }
            }
            S::Chain(v, k, els, e) => {
                let c = self.eval(e)?.wrapping_rem(8);
                let x = self.v[*v as usize];
                let arm = k.iter().position(|&k| i64::from(k) == c);
                self.v[*v as usize] = match arm {
                    Some(0) => x.checked_add(1).ok_or_else(overflow)?,
                    Some(1) => x.checked_sub(3).ok_or_else(overflow)?,
                    Some(2) => x.checked_mul(2).ok_or_else(overflow)?,
                    Some(_) => 11,
                    None if *els => c,
                    None => x,
                };
            }
            S::LoopIf(v, n, e) => {
                for i in 0..i64::from(*n) {
                    let x = self.v[*v as usize];
                    self.v[*v as usize] = if x.wrapping_rem(3) == 0 {
                        self.eval(e)?.checked_add(i).ok_or_else(overflow)?
                    } else {
                        x.checked_add(1).ok_or_else(overflow)?
                    };
                }
            }
            S::FloatLoop(v, k, n, e) => {
                for i in 0..i64::from(*n) {
                    let x = self.eval(e)?.checked_add(i).ok_or_else(overflow)?;
                    self.v[*v as usize] = scaled(x, *k)?;
                }
            }
            S::Rec(v, a, b) => {
                // Fields in the literal's order: q, then p.
                let q = self.eval(b)?;
                let p = self.eval(a)?;
                let cp = p.checked_add(1).ok_or_else(overflow)?;
                self.v[*v as usize] = if cp == p {
                    0
                } else {
                    q.checked_sub(cp.checked_mul(2).ok_or_else(overflow)?)
                        .ok_or_else(overflow)?
                };
            }
            S::List(v, a, b, k) => {
                let mut xs = vec![self.eval(a)?, self.eval(b)?];
                xs.push(self.v[*v as usize]);
                let k = self.eval(k)?.wrapping_rem(4);
                let Some(&at) = usize::try_from(k).ok().and_then(|i| xs.get(i)) else {
                    return Err(RefFault {
                        kind: format!("index {k} out of range for a list of length {}", xs.len()),
                        in_helper: false,
                    });
                };
                let last = xs.pop().unwrap_or(0);
                self.v[*v as usize] = at.checked_add(last).ok_or_else(overflow)?;
            }
            S::Match(v, e) => {
                let m = |x: i64| {
                    if x < 0 {
                        0
                    } else if x < 100 {
                        1
                    } else {
                        2
                    }
                };
                let which = m(self.eval(e)?);
                let x = &mut self.v[*v as usize];
                match which {
                    0 => *x = x.checked_sub(1).ok_or_else(overflow)?,
                    _ => {
                        if m(*x) == 2 {
                            *x = x.checked_mul(2).ok_or_else(overflow)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    pub fn run(&mut self, body: &[S], ret: &E) -> RefResult {
        let mut line = FIRST_LINE;
        let mut r: Ev<i64> = Ok(0);
        for st in body {
            if let Err(f) = self.stmt(st) {
                r = Err(f);
                break;
            }
            line += 1;
        }
        if r.is_ok() {
            r = self.eval(ret);
        }
        match r {
            Ok(x) => RefResult::Value(x),
            Err(f) if f.in_helper => RefResult::Fault(format!("{} in `helper` at line 1", f.kind)),
            Err(f) => RefResult::Fault(format!("{} in `main` at line {line}", f.kind)),
        }
    }
}

/// `int(floor(float(x) * SCALES[k] + 0.25))`, as `S::Float` computes it.
fn scaled(x: i64, k: u8) -> Ev<i64> {
    let scale: f64 = SCALES[k as usize % SCALES.len()].parse().expect("scale");
    to_int((x as f64 * scale + 0.25).floor())
}

/// `int(fl)` of a floored float: out of range faults.
fn to_int(fl: f64) -> Ev<i64> {
    if fl.is_nan() || !(-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0).contains(&fl) {
        return Err(RefFault {
            kind: format!("failed conversion: int({fl}) is out of range"),
            in_helper: false,
        });
    }
    Ok(fl as i64)
}
