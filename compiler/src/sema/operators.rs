//! The binary operators, in one table: for an operator and its operand
//! types, the result type (the checker), the instruction that computes it
//! (code generation) and so the value of constant operands (the folder,
//! which evaluates that instruction with `rpl_bytecode::ops`, the VM's own
//! arithmetic). `spec/semantics.md` prints the same table in words.

use crate::ast::BinaryOp;
use rpl_bytecode::instr::{Instr, Reg};
use rpl_bytecode::module::Const;
use rpl_bytecode::{ops, Type};

/// The instruction an operator becomes: `dst := a OP b` (operands
/// swapped for `>`, `>=` and `float * duration`), or the short-circuit
/// logic of `&&` and `||`, which code generation lowers to jumps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // the instructions of the same names
pub enum Code {
    AddI,
    SubI,
    MulI,
    DivI,
    RemI,
    AddF,
    SubF,
    MulF,
    DivF,
    RemF,
    MulDF,
    DivDF,
    DivDD,
    Concat,
    EqI,
    NeI,
    LtI,
    LeI,
    EqF,
    NeF,
    LtF,
    LeF,
    EqS,
    NeS,
    LtS,
    LeS,
    EqA,
    NeA,
    And,
    Or,
}

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binary {
    /// The result type.
    pub ty: Type,
    /// What computes it.
    pub code: Code,
    /// Whether the instruction takes the operands the other way round.
    pub swap: bool,
}

/// `a op b`, if the operator is defined on those types.
pub fn binary(op: BinaryOp, a: Type, b: Type) -> Option<Binary> {
    use BinaryOp::*;
    use Type::*;
    let row = |ty, code| {
        Some(Binary {
            ty,
            code,
            swap: false,
        })
    };
    let swapped = |ty, code| {
        Some(Binary {
            ty,
            code,
            swap: true,
        })
    };
    match (op, a, b) {
        (And, Bool, Bool) => row(Bool, Code::And),
        (Or, Bool, Bool) => row(Bool, Code::Or),
        // Equality on any type but unit, both sides the same.
        (Eq | Ne, x, y) if x == y && x != Unit => {
            let eq = op == Eq;
            let code = match x {
                Float => [Code::EqF, Code::NeF],
                String => [Code::EqS, Code::NeS],
                Record(_) | List(_) => [Code::EqA, Code::NeA],
                _ => [Code::EqI, Code::NeI],
            };
            row(Bool, code[usize::from(!eq)])
        }
        // Order on the ordered types; `a > b` is `b < a`, `a >= b` is `b <= a`.
        (Lt | Le | Gt | Ge, x, y) if x == y && x.is_ordered() => {
            let (lt, le) = match x {
                Float => (Code::LtF, Code::LeF),
                String => (Code::LtS, Code::LeS),
                _ => (Code::LtI, Code::LeI),
            };
            match op {
                Lt => row(Bool, lt),
                Le => row(Bool, le),
                Gt => swapped(Bool, lt),
                _ => swapped(Bool, le),
            }
        }
        (Add, Int, Int) => row(Int, Code::AddI),
        (Sub, Int, Int) => row(Int, Code::SubI),
        (Mul, Int, Int) => row(Int, Code::MulI),
        (Div, Int, Int) => row(Int, Code::DivI),
        (Rem, Int, Int) => row(Int, Code::RemI),
        (Add, Float, Float) => row(Float, Code::AddF),
        (Sub, Float, Float) => row(Float, Code::SubF),
        (Mul, Float, Float) => row(Float, Code::MulF),
        (Div, Float, Float) => row(Float, Code::DivF),
        (Rem, Float, Float) => row(Float, Code::RemF),
        // Durations are integer microseconds.
        (Add, Duration, Duration) => row(Duration, Code::AddI),
        (Sub, Duration, Duration) => row(Duration, Code::SubI),
        (Rem, Duration, Duration) => row(Duration, Code::RemI),
        (Mul, Duration, Int) | (Mul, Int, Duration) => row(Duration, Code::MulI),
        (Div, Duration, Int) => row(Duration, Code::DivI),
        (Mul, Duration, Float) => row(Duration, Code::MulDF),
        (Mul, Float, Duration) => swapped(Duration, Code::MulDF),
        (Div, Duration, Float) => row(Duration, Code::DivDF),
        (Div, Duration, Duration) => row(Float, Code::DivDD),
        (Add, String, String) => row(String, Code::Concat),
        _ => None,
    }
}

impl Code {
    /// The instruction `dst := a OP b`; `None` for `&&` and `||`.
    pub fn instr(self, dst: u8, a: u8, b: u8) -> Option<Instr> {
        let (dst, a, b) = (Reg(dst), Reg(a), Reg(b));
        Some(match self {
            Code::AddI => Instr::AddI { dst, a, b },
            Code::SubI => Instr::SubI { dst, a, b },
            Code::MulI => Instr::MulI { dst, a, b },
            Code::DivI => Instr::DivI { dst, a, b },
            Code::RemI => Instr::RemI { dst, a, b },
            Code::AddF => Instr::AddF { dst, a, b },
            Code::SubF => Instr::SubF { dst, a, b },
            Code::MulF => Instr::MulF { dst, a, b },
            Code::DivF => Instr::DivF { dst, a, b },
            Code::RemF => Instr::RemF { dst, a, b },
            Code::MulDF => Instr::MulDF { dst, a, b },
            Code::DivDF => Instr::DivDF { dst, a, b },
            Code::DivDD => Instr::DivDD { dst, a, b },
            Code::Concat => Instr::Concat { dst, a, b },
            Code::EqI => Instr::EqI { dst, a, b },
            Code::NeI => Instr::NeI { dst, a, b },
            Code::LtI => Instr::LtI { dst, a, b },
            Code::LeI => Instr::LeI { dst, a, b },
            Code::EqF => Instr::EqF { dst, a, b },
            Code::NeF => Instr::NeF { dst, a, b },
            Code::LtF => Instr::LtF { dst, a, b },
            Code::LeF => Instr::LeF { dst, a, b },
            Code::EqS => Instr::EqS { dst, a, b },
            Code::NeS => Instr::NeS { dst, a, b },
            Code::LtS => Instr::LtS { dst, a, b },
            Code::LeS => Instr::LeS { dst, a, b },
            Code::EqA => Instr::EqA { dst, a, b },
            Code::NeA => Instr::NeA { dst, a, b },
            Code::And | Code::Or => return None,
        })
    }

    /// What the instruction computes on constant operands (in its own
    /// order), as the VM would; `None` where it would fault, so that the
    /// fault stays at run time.
    pub fn eval(self, a: Const, b: Const) -> Option<Const> {
        use Const::{Float as F, Int as I, Str as S};
        let bit = |x: bool| I(x as i64);
        Some(match (self, a, b) {
            (Code::AddI, I(x), I(y)) => I(ops::add_i(x, y).ok()?),
            (Code::SubI, I(x), I(y)) => I(ops::sub_i(x, y).ok()?),
            (Code::MulI, I(x), I(y)) => I(ops::mul_i(x, y).ok()?),
            (Code::DivI, I(x), I(y)) => I(ops::div_i(x, y).ok()?),
            (Code::RemI, I(x), I(y)) => I(ops::rem_i(x, y).ok()?),
            (Code::AddF, F(x), F(y)) => F(x + y),
            (Code::SubF, F(x), F(y)) => F(x - y),
            (Code::MulF, F(x), F(y)) => F(x * y),
            (Code::DivF, F(x), F(y)) => F(x / y),
            (Code::RemF, F(x), F(y)) => F(ops::rem_f(x, y)),
            (Code::MulDF, I(d), F(x)) => I(ops::mul_df(d, x).ok()?),
            (Code::DivDF, I(d), F(x)) => I(ops::div_df(d, x).ok()?),
            (Code::DivDD, I(x), I(y)) => F(ops::div_dd(x, y)),
            (Code::Concat, S(x), S(y)) => S(x + &y),
            (Code::EqI, I(x), I(y)) => bit(x == y),
            (Code::NeI, I(x), I(y)) => bit(x != y),
            (Code::LtI, I(x), I(y)) => bit(x < y),
            (Code::LeI, I(x), I(y)) => bit(x <= y),
            (Code::EqF, F(x), F(y)) => bit(x == y),
            (Code::NeF, F(x), F(y)) => bit(x != y),
            (Code::LtF, F(x), F(y)) => bit(x < y),
            (Code::LeF, F(x), F(y)) => bit(x <= y),
            (Code::EqS, S(x), S(y)) => bit(x == y),
            (Code::NeS, S(x), S(y)) => bit(x != y),
            (Code::LtS, S(x), S(y)) => bit(x < y),
            (Code::LeS, S(x), S(y)) => bit(x <= y),
            // Item by item, floats as IEEE (NaN is unequal to itself).
            (Code::EqA, x @ Const::Agg(..), y @ Const::Agg(..)) => bit(x == y),
            (Code::NeA, x @ Const::Agg(..), y @ Const::Agg(..)) => bit(x != y),
            (Code::And, I(x), I(y)) => bit(x != 0 && y != 0),
            (Code::Or, I(x), I(y)) => bit(x != 0 || y != 0),
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use BinaryOp::*;

    #[test]
    fn rows_as_the_semantics_gives_them() {
        let t = |op, a, b| binary(op, a, b).map(|r| (r.ty, r.code, r.swap));
        assert_eq!(
            t(Add, Type::Int, Type::Int),
            Some((Type::Int, Code::AddI, false))
        );
        assert_eq!(
            t(Mul, Type::Float, Type::Duration),
            Some((Type::Duration, Code::MulDF, true))
        );
        assert_eq!(
            t(Div, Type::Duration, Type::Duration),
            Some((Type::Float, Code::DivDD, false))
        );
        assert_eq!(
            t(Gt, Type::String, Type::String),
            Some((Type::Bool, Code::LtS, true))
        );
        assert_eq!(
            t(Eq, Type::Record(0), Type::Record(0)).map(|r| r.1),
            Some(Code::EqA)
        );
        assert_eq!(t(Lt, Type::Bool, Type::Bool), None, "bool has no order");
        assert_eq!(t(Add, Type::Int, Type::Float), None);
        assert_eq!(t(Eq, Type::Unit, Type::Unit), None);
        assert_eq!(t(Sub, Type::String, Type::String), None);
    }

    #[test]
    fn every_code_but_the_logic_is_one_instruction() {
        for op in [Or, And, Eq, Ne, Lt, Le, Gt, Ge, Add, Sub, Mul, Div, Rem] {
            for a in [
                Type::Int,
                Type::Float,
                Type::Bool,
                Type::String,
                Type::Duration,
            ] {
                for b in [
                    Type::Int,
                    Type::Float,
                    Type::Bool,
                    Type::String,
                    Type::Duration,
                ] {
                    if let Some(r) = binary(op, a, b) {
                        let logic = matches!(r.code, Code::And | Code::Or);
                        assert_eq!(r.code.instr(2, 0, 1).is_none(), logic, "{op:?} {a} {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn constants_fold_as_the_vm_computes_and_not_where_it_faults() {
        use Const::{Float as F, Int as I};
        assert_eq!(Code::RemI.eval(I(i64::MIN), I(-1)), Some(I(0)));
        assert_eq!(Code::DivI.eval(I(1), I(0)), None);
        assert_eq!(Code::AddI.eval(I(i64::MAX), I(1)), None);
        assert_eq!(Code::MulDF.eval(I(3), F(0.5)), Some(I(2)));
        assert_eq!(Code::EqF.eval(F(f64::NAN), F(f64::NAN)), Some(I(0)));
        assert_eq!(
            Code::AddI.eval(F(1.0), F(2.0)),
            None,
            "wrong kinds do not fold"
        );
    }
}
