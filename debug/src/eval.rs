//! Expressions over a position's names, for conditional breakpoints and
//! a debug console: RPL's expression syntax for reading, not running.
//!
//! Names are the frame's locals, then the globals, then the sensors.
//! `p.x` reads a field, `xs[i]` an element (a map's entry by key),
//! `Mode::Idle` an enum variant; `- not * / % + - < <= > >= == != and or`
//! work as in RPL, except that an int meets a float as a float (a
//! debugger's convenience). Nothing is written and nothing is called, so
//! an expression cannot change the run.

use crate::snapshot::Var;
use rpl_bytecode::{Module, Type, TypeDef, Value};

/// Evaluates `src` with `names` (searched in order).
///
/// # Errors
/// What does not read or does not fit, with the column where.
pub fn eval(src: &str, names: &[&[Var]], m: &Module) -> Result<Var, String> {
    let toks = lex(src)?;
    let mut p = Parser {
        toks,
        at: 0,
        names,
        m,
    };
    let v = p.or()?;
    match p.toks.get(p.at) {
        None => Ok(v),
        Some((col, t)) => Err(format!("column {col}: unexpected `{t}`")),
    }
}

/// Whether `v` is a true bool (a condition that holds).
pub fn holds(v: &Var) -> bool {
    v.ty == Type::Bool && v.value == Value::Int(1)
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Int(i64),
    Float(f64),
    Str(String),
    Name(String),
    Punct(&'static str),
}

impl std::fmt::Display for Tok {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tok::Int(n) => write!(f, "{n}"),
            Tok::Float(x) => write!(f, "{x}"),
            Tok::Str(s) => write!(f, "{s:?}"),
            Tok::Name(n) => f.write_str(n),
            Tok::Punct(p) => f.write_str(p),
        }
    }
}

const PUNCT: [&str; 18] = [
    "::", "<=", ">=", "==", "!=", "(", ")", "[", "]", ".", "-", "*", "/", "%", "+", "<", ">", "!",
];

fn lex(src: &str) -> Result<Vec<(usize, Tok)>, String> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let col = i + 1;
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'_') {
                i += 1;
            }
            let float = i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit();
            if float {
                i += 1;
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            let text: String = src[start..i].chars().filter(|&c| c != '_').collect();
            out.push((
                col,
                if float {
                    Tok::Float(
                        text.parse()
                            .map_err(|_| format!("column {col}: a bad number"))?,
                    )
                } else {
                    Tok::Int(
                        text.parse()
                            .map_err(|_| format!("column {col}: a bad number"))?,
                    )
                },
            ));
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push((col, Tok::Name(src[start..i].to_owned())));
        } else if c == b'"' {
            let start = i + 1;
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += 1;
            }
            if i >= b.len() {
                return Err(format!("column {col}: a string that does not end"));
            }
            out.push((col, Tok::Str(src[start..i].to_owned())));
            i += 1;
        } else if let Some(p) = PUNCT.iter().find(|p| src[i..].starts_with(**p)) {
            out.push((col, Tok::Punct(p)));
            i += p.len();
        } else {
            return Err(format!(
                "column {col}: `{}` is not part of an expression",
                src[i..].chars().next().unwrap_or('?')
            ));
        }
    }
    Ok(out)
}

struct Parser<'a> {
    toks: Vec<(usize, Tok)>,
    at: usize,
    names: &'a [&'a [Var]],
    m: &'a Module,
}

fn scalar(ty: Type, value: Value) -> Var {
    Var {
        name: String::new(),
        ty,
        value,
    }
}

fn bool_var(b: bool) -> Var {
    scalar(Type::Bool, Value::Int(b as i64))
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.at).map(|t| &t.1)
    }

    fn col(&self) -> usize {
        self.toks
            .get(self.at)
            .map_or_else(|| self.toks.last().map_or(1, |t| t.0 + 1), |t| t.0)
    }

    fn eat(&mut self, p: &str) -> bool {
        let hit = matches!(self.peek(), Some(Tok::Punct(q)) if *q == p)
            || matches!(self.peek(), Some(Tok::Name(n)) if n == p);
        if hit {
            self.at += 1;
        }
        hit
    }

    fn err<T>(&self, m: impl std::fmt::Display) -> Result<T, String> {
        Err(format!("column {}: {m}", self.col()))
    }

    fn or(&mut self) -> Result<Var, String> {
        let mut a = self.and()?;
        while self.eat("or") {
            let b = self.and()?;
            a = bool_var(self.truth(&a)? || self.truth(&b)?);
        }
        Ok(a)
    }

    fn and(&mut self) -> Result<Var, String> {
        let mut a = self.cmp()?;
        while self.eat("and") {
            let b = self.cmp()?;
            a = bool_var(self.truth(&a)? && self.truth(&b)?);
        }
        Ok(a)
    }

    fn truth(&self, v: &Var) -> Result<bool, String> {
        match (v.ty, &v.value) {
            (Type::Bool, Value::Int(n)) => Ok(*n != 0),
            _ => self.err("`and`, `or` and `not` take bools"),
        }
    }

    fn cmp(&mut self) -> Result<Var, String> {
        let a = self.sum()?;
        for op in ["<=", ">=", "==", "!=", "<", ">"] {
            if self.eat(op) {
                let b = self.sum()?;
                return self.compare(op, &a, &b);
            }
        }
        Ok(a)
    }

    fn compare(&self, op: &str, a: &Var, b: &Var) -> Result<Var, String> {
        use std::cmp::Ordering;
        let ord: Option<Ordering> = match (&a.value, &b.value) {
            (Value::Int(x), Value::Int(y)) if same_kind(a.ty, b.ty) => Some(x.cmp(y)),
            (Value::Str(x), Value::Str(y)) => Some(x.as_str().cmp(y.as_str())),
            (Value::Agg(_), Value::Agg(_)) if a.ty == b.ty && (op == "==" || op == "!=") => {
                return Ok(bool_var((a.value == b.value) == (op == "==")));
            }
            _ => match (num(a), num(b)) {
                (Some(x), Some(y)) => x.partial_cmp(&y),
                _ => {
                    return self.err(format!(
                        "cannot compare {} with {}",
                        a.ty_name(self.m),
                        b.ty_name(self.m)
                    ))
                }
            },
        };
        Ok(bool_var(match (op, ord) {
            (_, None) => op == "!=",
            ("<", Some(o)) => o == Ordering::Less,
            ("<=", Some(o)) => o != Ordering::Greater,
            (">", Some(o)) => o == Ordering::Greater,
            (">=", Some(o)) => o != Ordering::Less,
            ("==", Some(o)) => o == Ordering::Equal,
            (_, Some(o)) => o != Ordering::Equal,
        }))
    }

    fn sum(&mut self) -> Result<Var, String> {
        let mut a = self.product()?;
        loop {
            let op = if self.eat("+") {
                '+'
            } else if self.eat("-") {
                '-'
            } else {
                return Ok(a);
            };
            let b = self.product()?;
            a = self.arith(op, &a, &b)?;
        }
    }

    fn product(&mut self) -> Result<Var, String> {
        let mut a = self.unary()?;
        loop {
            let op = if self.eat("*") {
                '*'
            } else if self.eat("/") {
                '/'
            } else if self.eat("%") {
                '%'
            } else {
                return Ok(a);
            };
            let b = self.unary()?;
            a = self.arith(op, &a, &b)?;
        }
    }

    fn arith(&self, op: char, a: &Var, b: &Var) -> Result<Var, String> {
        if let (Value::Int(x), Value::Int(y), true) = (&a.value, &b.value, a.ty == b.ty) {
            if matches!(a.ty, Type::Int | Type::Duration) {
                let r = match op {
                    '+' => x.checked_add(*y),
                    '-' => x.checked_sub(*y),
                    '*' => x.checked_mul(*y),
                    '/' => x.checked_div(*y),
                    _ => x.checked_rem(*y),
                };
                return match r {
                    Some(n) => Ok(scalar(a.ty, Value::Int(n))),
                    None => self.err("overflow or division by zero"),
                };
            }
        }
        if let (Value::Str(x), Value::Str(y), '+') = (&a.value, &b.value, op) {
            let text = format!("{}{}", x.as_str(), y.as_str());
            return Ok(scalar(
                Type::String,
                Value::Str(rpl_bytecode::Str::unmetered(text)),
            ));
        }
        match (num(a), num(b)) {
            (Some(x), Some(y)) => Ok(scalar(
                Type::Float,
                Value::Float(match op {
                    '+' => x + y,
                    '-' => x - y,
                    '*' => x * y,
                    '/' => x / y,
                    _ => x % y,
                }),
            )),
            _ => self.err(format!(
                "`{op}` does not take {} and {}",
                a.ty_name(self.m),
                b.ty_name(self.m)
            )),
        }
    }

    fn unary(&mut self) -> Result<Var, String> {
        if self.eat("-") {
            let v = self.unary()?;
            return match (&v.value, v.ty) {
                (Value::Int(n), Type::Int | Type::Duration) => match n.checked_neg() {
                    Some(n) => Ok(scalar(v.ty, Value::Int(n))),
                    None => self.err("overflow"),
                },
                (Value::Float(x), _) => Ok(scalar(Type::Float, Value::Float(-x))),
                _ => self.err("`-` takes a number"),
            };
        }
        if self.eat("not") || self.eat("!") {
            let v = self.unary()?;
            return Ok(bool_var(!self.truth(&v)?));
        }
        self.postfix()
    }

    fn postfix(&mut self) -> Result<Var, String> {
        let mut v = self.atom()?;
        loop {
            if self.eat(".") {
                let Some(Tok::Name(field)) = self.peek().cloned() else {
                    return self.err("expected a field name after `.`");
                };
                self.at += 1;
                let fields = v.children(self.m);
                let is_record = matches!(
                    v.ty.def().and_then(|d| self.m.types.get(d as usize)),
                    Some(TypeDef::Record { .. })
                );
                match fields.into_iter().find(|f| is_record && f.name == field) {
                    Some(f) => v = f,
                    None => {
                        return self.err(format!("{} has no field `{field}`", v.ty_name(self.m)))
                    }
                }
            } else if self.eat("[") {
                let key = self.or()?;
                if !self.eat("]") {
                    return self.err("expected `]`");
                }
                let want = match (&key.value, key.ty) {
                    (Value::Int(i), Type::Int) => format!("[{i}]"),
                    _ => format!("[{}]", key.show(self.m)),
                };
                let children = v.children(self.m);
                let len = children.len();
                match children.into_iter().find(|c| c.name == want) {
                    Some(c) => v = c,
                    None => {
                        return self.err(format!(
                            "no element {want} in {} of {len}",
                            v.ty_name(self.m)
                        ))
                    }
                }
            } else {
                return Ok(v);
            }
        }
    }

    fn atom(&mut self) -> Result<Var, String> {
        let Some(t) = self.peek().cloned() else {
            return self.err("expected a value");
        };
        self.at += 1;
        match t {
            Tok::Int(n) => Ok(scalar(Type::Int, Value::Int(n))),
            Tok::Float(x) => Ok(scalar(Type::Float, Value::Float(x))),
            Tok::Str(s) => Ok(scalar(
                Type::String,
                Value::Str(rpl_bytecode::Str::unmetered(s)),
            )),
            Tok::Punct("(") => {
                let v = self.or()?;
                if !self.eat(")") {
                    return self.err("expected `)`");
                }
                Ok(v)
            }
            Tok::Name(n) if n == "true" || n == "false" => Ok(bool_var(n == "true")),
            Tok::Name(n) if self.eat("::") => {
                let Some(Tok::Name(variant)) = self.peek().cloned() else {
                    return self.err("expected a variant after `::`");
                };
                self.at += 1;
                for (i, d) in self.m.types.iter().enumerate() {
                    if let TypeDef::Enum { name, variants } = d {
                        if *name == n {
                            return match variants.iter().position(|v| *v == variant) {
                                Some(k) => Ok(scalar(Type::Enum(i as u16), Value::Int(k as i64))),
                                None => self.err(format!("{n} has no variant `{variant}`")),
                            };
                        }
                    }
                }
                self.err(format!("no enum `{n}`"))
            }
            Tok::Name(n) => {
                // `p.x` of a record local held as its fields (an
                // unpacked `let`: its locals are named `p.x`, `p.y`).
                if let (Some(Tok::Punct(".")), Some((_, Tok::Name(f)))) =
                    (self.peek(), self.toks.get(self.at + 1))
                {
                    let dotted = format!("{n}.{f}");
                    for scope in self.names {
                        if let Some(v) = scope.iter().find(|v| v.name == dotted) {
                            self.at += 2;
                            return Ok(v.clone());
                        }
                    }
                }
                for scope in self.names {
                    if let Some(v) = scope.iter().find(|v| v.name == n) {
                        return Ok(v.clone());
                    }
                }
                self.at -= 1;
                self.err(format!("nothing is named `{n}` here"))
            }
            other => {
                self.at -= 1;
                self.err(format!("unexpected `{other}`"))
            }
        }
    }
}

fn same_kind(a: Type, b: Type) -> bool {
    a == b || matches!((a, b), (Type::Int, Type::Int))
}

fn num(v: &Var) -> Option<f64> {
    match (&v.value, v.ty) {
        (Value::Int(n), Type::Int) => Some(*n as f64),
        (Value::Float(x), _) => Some(*x),
        _ => None,
    }
}

impl Var {
    fn ty_name(&self, m: &Module) -> String {
        rpl_bytecode::type_name(&m.types, self.ty)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn module() -> Module {
        rpl_compiler::compile(
            "type P = { x: float, y: float }; enum Mode { Idle, Busy } \
             var ps: [P; 4] = [P { x: 1.0, y: 2.0 }]; var mode: Mode = Mode::Busy; $B { }",
            "e.rpl",
        )
        .expect("compiles")
        .module
    }

    #[test]
    fn names_fields_elements_and_operators() {
        let m = module();
        let g: Vec<Var> = m
            .globals
            .iter()
            .map(|g| Var {
                name: g.name.clone(),
                ty: g.ty,
                value: g.init.value(&m.types),
            })
            .collect();
        let locals = vec![
            Var {
                name: "n".into(),
                ty: Type::Int,
                value: Value::Int(7),
            },
            // An unpacked record local's field.
            Var {
                name: "p.x".into(),
                ty: Type::Float,
                value: Value::Float(1.5),
            },
        ];
        let names: [&[Var]; 2] = [&locals, &g];
        let show = |e: &str| eval(e, &names, &m).map(|v| v.show(&m));
        assert_eq!(show("n * 2 + 1").as_deref(), Ok("15"));
        assert_eq!(show("p.x * 2.0").as_deref(), Ok("3.0"));
        assert!(show("p.y").is_err());
        assert_eq!(show("ps[0].y").as_deref(), Ok("2.0"));
        assert_eq!(show("ps[0].x + n").as_deref(), Ok("8.0"));
        assert_eq!(
            show("mode == Mode::Busy and not (n < 3)").as_deref(),
            Ok("true")
        );
        assert_eq!(show("\"a\" + \"b\"").as_deref(), Ok("\"ab\""));
        assert!(show("ps[1]").unwrap_err().contains("no element [1]"));
        assert!(show("ps[0].z").unwrap_err().contains("no field `z`"));
        assert!(show("nope")
            .unwrap_err()
            .contains("column 1: nothing is named `nope`"));
        assert!(show("n +").unwrap_err().contains("expected a value"));
        assert!(show("n $").unwrap_err().contains("column 3"));
        assert!(show("1 / 0").unwrap_err().contains("division by zero"));
        assert!(show("n and true").unwrap_err().contains("take bools"));
    }
}
