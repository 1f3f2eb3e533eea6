//! The generated language shared by the differential proptest
//! (`vm/tests/generated.rs`) and the `differential` fuzz target: its tree,
//! its RPL source, and a reference evaluator written from
//! `spec/semantics.md`, independent of the compiler and the VM.
#![allow(dead_code)]

#[derive(Debug, Clone)]
pub enum E {
    A,
    B,
    Var(u8),
    Lit(i16),
    Bin(&'static str, Box<E>, Box<E>),
    Call(Box<E>),
}

pub fn show(e: &E) -> String {
    match e {
        E::A => "a".into(),
        E::B => "b".into(),
        E::Var(i) => format!("v{i}"),
        E::Lit(n) => format!("({n})"),
        E::Bin(op, a, b) => format!("({} {op} {})", show(a), show(b)),
        E::Call(a) => format!("helper({})", show(a)),
    }
}

#[derive(Debug, Clone)]
pub enum S {
    Set(u8, E),
    If(E, E, u8, E),
    Loop(u8, u8, E),
    Float(u8, E),
}

pub fn program(body: &[S], ret: &E) -> String {
    let mut s = String::from(
        "fn helper(x: int) -> int { if x > 1000 { return x / 7; } return x * 3 - 1; }\n\
         fn main(a: int, b: int) -> int {\n  let v0 = 1;\n  let v1 = a;\n  let v2 = b;\n",
    );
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
            S::Float(v, e) => {
                s += &format!(
                    "  let f{v} = float({}) * 0.5 + 0.25; v{v} = int(floor(f{v}));\n",
                    show(e)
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
    Fault(&'static str),
}

pub type Ev<T> = Result<T, &'static str>;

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
                .ok_or("overflow")
        }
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
                    "+" => l.checked_add(r).ok_or("overflow")?,
                    "-" => l.checked_sub(r).ok_or("overflow")?,
                    "*" => l.checked_mul(r).ok_or("overflow")?,
                    "/" if r == 0 => return Err("division by zero"),
                    "/" => l.checked_div(r).ok_or("overflow")?,
                    "%" if r == 0 => return Err("division by zero"),
                    _ => l.wrapping_rem(r),
                }
            }
        })
    }

    pub fn run(&mut self, body: &[S], ret: &E) -> RefResult {
        let r: Ev<i64> = (|| {
            for st in body {
                match st {
                    S::Set(v, e) => self.v[*v as usize] = self.eval(e)?,
                    S::If(a, b, v, e) => {
                        if self.eval(a)? < self.eval(b)? {
                            self.v[*v as usize] = self.eval(e)?;
                        } else {
                            self.v[*v as usize] =
                                self.v[*v as usize].checked_add(1).ok_or("overflow")?;
                        }
                    }
                    S::Loop(v, n, e) => {
                        for i in 0..*n as i64 {
                            self.v[*v as usize] = self.eval(e)?.checked_add(i).ok_or("overflow")?;
                            if self.v[*v as usize] > 100_000 {
                                break;
                            }
                        }
                    }
                    S::Float(v, e) => {
                        let f = self.eval(e)? as f64 * 0.5 + 0.25;
                        let fl = f.floor();
                        if fl.is_nan()
                            || !(-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0)
                                .contains(&fl)
                        {
                            return Err("conversion");
                        }
                        self.v[*v as usize] = fl as i64;
                    }
                }
            }
            self.eval(ret)
        })();
        match r {
            Ok(x) => RefResult::Value(x),
            Err(f) => RefResult::Fault(f),
        }
    }
}
