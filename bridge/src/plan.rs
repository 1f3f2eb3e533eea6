//! How a binding's values sit in a message, compiled once at bind time
//! from the message's definition and the program's types: by field name,
//! a message is a record, a nested message a nested record, an array a
//! bounded list, `builtin_interfaces` `Time`/`Duration` a duration, an
//! integer field an enum (by variant number). Whatever does not fit is an
//! error here, with the field's path, not a surprise on the robot.
//! [`crate::cdr`] and [`crate::codec`] walk the plan to read and write.

use crate::iface::{Arity, Base, FieldType, MsgType, Prim};
use rpl_bytecode::{type_name, Type, TypeDef};
use std::sync::Arc;

/// How one message value becomes one RPL value, and back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Conv {
    /// `bool` ↔ bool.
    Bool,
    /// Any integer field (and `byte`, `char`) ↔ int.
    Int,
    /// `float32`/`float64` ↔ float.
    Float,
    /// `string` ↔ string.
    Str,
    /// An integer field ↔ an enum: the wire value of each variant, in
    /// order (the message's constants named for the variants, else the
    /// variant's number).
    Enum(Arc<[i64]>),
    /// `builtin_interfaces/msg/Time` or `Duration` (`sec`, `nanosec`) ↔
    /// duration in microseconds (nanoseconds below a microsecond are cut).
    Duration,
    /// A nested message ↔ a record: for each message field, the record
    /// field it fills (and how), or none; then the record's field count.
    Record(Vec<Option<(usize, Conv)>>, usize),
    /// An array or sequence ↔ a list of this capacity.
    List(Box<Conv>, u16),
}

/// What a binding does with one part of a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Node {
    /// Not named: read past (and checked) on the way in, written as its
    /// default (from the definition, else zero) on the way out.
    Skip,
    /// The binding's value number `.0`.
    Out(usize, Conv),
    /// A nested message some of whose fields are named, one node per field.
    Fields(Vec<Node>),
}

/// A compiled plan: which values a binding reads from or writes to a
/// message of one type.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The message type.
    pub msg: Arc<MsgType>,
    /// What happens to the message as a whole.
    pub root: Node,
    /// The RPL types of the binding's values, in order.
    pub types: Vec<Type>,
}

impl Plan {
    /// A plan for values of `targets` (path in the message, RPL type); the
    /// path `""` is the whole message. `types` is the program's type table.
    ///
    /// # Errors
    /// A path the message does not have, two paths that overlap, or a
    /// value whose type does not fit its field, saying which and why.
    pub fn new(
        msg: &Arc<MsgType>,
        targets: &[(&str, Type)],
        types: &[TypeDef],
    ) -> Result<Plan, String> {
        let mut root = Node::Skip;
        for (i, (path, ty)) in targets.iter().enumerate() {
            if path.is_empty() {
                if root != Node::Skip {
                    return Err(overlap(path, targets));
                }
                root = Node::Out(i, conv_msg(&msg.name, msg, "", *ty, types)?);
                continue;
            }
            place(&mut root, msg, &msg.name, path, 0, i, *ty, types, targets)?;
        }
        Ok(Plan {
            msg: msg.clone(),
            root,
            types: targets.iter().map(|t| t.1).collect(),
        })
    }

    /// How many values the binding reads or writes.
    pub fn len(&self) -> usize {
        self.types.len()
    }

    /// Whether it names nothing in the message.
    pub fn is_empty(&self) -> bool {
        self.types.is_empty()
    }
}

fn overlap(path: &str, targets: &[(&str, Type)]) -> String {
    let others: Vec<&str> = targets
        .iter()
        .map(|t| {
            if t.0.is_empty() {
                "the whole message"
            } else {
                t.0
            }
        })
        .collect();
    format!(
        "`{}` overlaps another part the binding names ({}): name each part of the message once",
        if path.is_empty() {
            "the whole message"
        } else {
            path
        },
        others.join(", ")
    )
}

#[allow(clippy::too_many_arguments)]
fn place(
    node: &mut Node,
    msg: &MsgType,
    root: &str,
    path: &str,
    from: usize,
    out: usize,
    ty: Type,
    types: &[TypeDef],
    targets: &[(&str, Type)],
) -> Result<(), String> {
    let rest = &path[from..];
    let (name, more) = match rest.find('.') {
        Some(d) => (&rest[..d], Some(from + d + 1)),
        None => (rest, None),
    };
    let here = &path[..from + name.len()];
    let Some((idx, field)) = msg.field(name) else {
        return Err(format!(
            "`{root}` has no field `{here}` (the fields of `{}`: {})",
            msg.name,
            msg.field_names()
        ));
    };
    if *node == Node::Skip {
        *node = Node::Fields(vec![Node::Skip; msg.fields.len()]);
    }
    let Node::Fields(nodes) = node else {
        return Err(overlap(path, targets));
    };
    let slot = &mut nodes[idx];
    match more {
        None => {
            if *slot != Node::Skip {
                return Err(overlap(path, targets));
            }
            *slot = Node::Out(
                out,
                conv_field(root, (msg, name), &field.ty, here, ty, types)?,
            );
            Ok(())
        }
        Some(next) => match (&field.ty.base, field.ty.arity) {
            (Base::Msg(m), Arity::One) => place(slot, m, root, path, next, out, ty, types, targets),
            _ => Err(format!(
                "`{here}` is {} in `{}`: a path goes only through nested messages, not into arrays or primitives",
                field.ty, msg.name
            )),
        },
    }
}

fn mismatch(
    root: &str,
    path: &str,
    ft: &dyn std::fmt::Display,
    ty: Type,
    types: &[TypeDef],
) -> String {
    if path.is_empty() {
        format!(
            "the message `{root}` is {ft}, the program's value is {}: a whole message maps onto a record (name a field with `field` or `args` for anything else)",
            type_name(types, ty)
        )
    } else {
        format!(
            "field `{path}` of `{root}` is {ft}, the program's value is {}",
            type_name(types, ty)
        )
    }
}

fn conv_field(
    root: &str,
    owner: (&MsgType, &str),
    ft: &FieldType,
    path: &str,
    ty: Type,
    types: &[TypeDef],
) -> Result<Conv, String> {
    if matches!(ft.base, Base::String { wide: true, .. }) {
        return Err(format!("field `{path}` of `{root}` is {ft}: wstring fields are not carried by the bridge (their CDR form differs between implementations)"));
    }
    if ft.arity == Arity::One {
        return conv_base(root, owner, &ft.base, path, ty, types).map_err(|e| {
            if e.is_empty() {
                mismatch(root, path, ft, ty, types)
            } else {
                e
            }
        });
    }
    let (Type::List(i), Some(TypeDef::List { elem, cap })) =
        (ty, ty.def().and_then(|i| types.get(i as usize)))
    else {
        return Err(format!(
            "{} (an array is a list: `[T; N]`)",
            mismatch(root, path, ft, ty, types)
        ));
    };
    let _ = i;
    if let Arity::Array(n) | Arity::Bounded(n) = ft.arity {
        if n > u32::from(*cap) {
            return Err(format!(
                "field `{path}` of `{root}` is {ft}, up to {n} elements; the program's {} holds {cap}",
                type_name(types, ty)
            ));
        }
    }
    let elem_conv = conv_base(root, owner, &ft.base, path, *elem, types).map_err(|e| {
        if e.is_empty() {
            format!(
                "the elements of `{path}` ({ft}) do not fit the program's {}",
                type_name(types, ty)
            )
        } else {
            e
        }
    })?;
    Ok(Conv::List(Box::new(elem_conv), *cap))
}

/// The conversion of one element; an empty error means "does not fit",
/// which the caller words.
fn conv_base(
    root: &str,
    owner: (&MsgType, &str),
    base: &Base,
    path: &str,
    ty: Type,
    types: &[TypeDef],
) -> Result<Conv, String> {
    match (base, ty) {
        (Base::Prim(Prim::Bool), Type::Bool) => Ok(Conv::Bool),
        (Base::Prim(p), Type::Int) if p.is_int() => Ok(Conv::Int),
        (Base::Prim(p), Type::Float) if p.is_float() => Ok(Conv::Float),
        (Base::Prim(p), Type::Enum(i)) if p.is_int() => match types.get(i as usize) {
            Some(TypeDef::Enum { variants, .. }) => {
                enum_values(owner, path, variants).map(Conv::Enum)
            }
            _ => Err(String::new()),
        },
        (Base::String { wide: false, .. }, Type::String) => Ok(Conv::Str),
        (Base::Msg(m), Type::Duration) if is_time(m) => Ok(Conv::Duration),
        (Base::Msg(m), Type::Record(_)) => conv_msg(root, m, path, ty, types),
        _ => Err(String::new()),
    }
}

/// The wire value of each of an enum's variants, read from the message's
/// constants: variant `NotCharging` of field `power_supply_status` is the
/// constant `POWER_SUPPLY_STATUS_NOT_CHARGING`, or else `NOT_CHARGING`
/// (ROS names a field's constants so: `GoalStatus.STATUS_ACCEPTED`). With
/// no variant named so, the variant's number is its value.
///
/// # Errors
/// Some variants named by constants and others not, a constant that is
/// not an integer, or two variants with one value.
fn enum_values(
    (msg, field): (&MsgType, &str),
    path: &str,
    variants: &[String],
) -> Result<Arc<[i64]>, String> {
    let prefix = format!("{}_", field.to_ascii_uppercase());
    let found: Vec<Option<(&str, Option<i64>)>> = variants
        .iter()
        .map(|v| {
            let snake = upper_snake(v);
            [format!("{prefix}{snake}"), snake]
                .into_iter()
                .find_map(|n| {
                    msg.constant(&n).map(|c| {
                        let value = match c.value {
                            crate::iface::Literal::Int(i) => i64::try_from(i).ok(),
                            _ => None,
                        };
                        (c.name.as_str(), value)
                    })
                })
        })
        .collect();
    if found.iter().all(Option::is_none) {
        return Ok((0..variants.len() as i64).collect());
    }
    let mut values = Vec::with_capacity(variants.len());
    for (v, f) in variants.iter().zip(&found) {
        match f {
            Some((_, Some(x))) => values.push(*x),
            Some((c, None)) => {
                return Err(format!(
                "field `{path}` of `{}`: the constant `{c}` for variant `{v}` is not an integer",
                msg.name
            ))
            }
            None => {
                let consts: Vec<&str> = msg.constants.iter().map(|c| c.name.as_str()).collect();
                return Err(format!(
                    "field `{path}` of `{}`: the enum's variants are named by the message's constants, but `{v}` has none (`{prefix}{}` or `{}`; the constants: {})",
                    msg.name,
                    upper_snake(v),
                    upper_snake(v),
                    consts.join(", ")
                ));
            }
        }
    }
    for (i, x) in values.iter().enumerate() {
        if let Some(j) = values[..i].iter().position(|y| y == x) {
            return Err(format!(
                "field `{path}` of `{}`: variants `{}` and `{}` are both {x}",
                msg.name, variants[j], variants[i]
            ));
        }
    }
    Ok(values.into())
}

/// `NotCharging` → `NOT_CHARGING`.
fn upper_snake(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 4);
    for (i, c) in s.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_uppercase());
    }
    out
}

/// `builtin_interfaces/msg/Time` and `Duration`: `int32 sec`, `uint32
/// nanosec`.
fn is_time(m: &MsgType) -> bool {
    matches!(
        m.name.as_str(),
        "builtin_interfaces/msg/Time" | "builtin_interfaces/msg/Duration"
    ) && m.fields.len() == 2
        && matches!(m.fields[0].ty.base, Base::Prim(Prim::Int32))
        && matches!(m.fields[1].ty.base, Base::Prim(Prim::UInt32))
}

fn conv_msg(
    root: &str,
    m: &MsgType,
    path: &str,
    ty: Type,
    types: &[TypeDef],
) -> Result<Conv, String> {
    if ty == Type::Duration && is_time(m) {
        return Ok(Conv::Duration);
    }
    let Some(TypeDef::Record { fields, .. }) = ty
        .def()
        .and_then(|i| types.get(i as usize))
        .filter(|_| matches!(ty, Type::Record(_)))
    else {
        return Err(mismatch(root, path, &m.name, ty, types));
    };
    let mut slots = vec![None; m.fields.len()];
    for (pos, (name, t)) in fields.iter().enumerate() {
        let sub = if path.is_empty() {
            name.clone()
        } else {
            format!("{path}.{name}")
        };
        let Some((idx, f)) = m.field(name) else {
            return Err(format!(
                "`{}` has no field `{sub}` for the record's field `{name}` (its fields: {})",
                m.name,
                m.field_names()
            ));
        };
        slots[idx] = Some((pos, conv_field(root, (m, name), &f.ty, &sub, *t, types)?));
    }
    Ok(Conv::Record(slots, fields.len()))
}

/// The path of the one primitive a message holds, going through nested
/// messages of one field each (`std_msgs/Float64` → `data`), if it holds
/// just one.
pub fn only_leaf(m: &MsgType) -> Option<String> {
    match m.fields.as_slice() {
        [f] => match (&f.ty.base, f.ty.arity) {
            (Base::Msg(n), Arity::One) => only_leaf(n).map(|p| format!("{}.{p}", f.name)),
            _ => Some(f.name.clone()),
        },
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iface::Store;
    use rpl_bytecode::Value;

    fn table() -> Vec<TypeDef> {
        vec![
            TypeDef::Record {
                name: "V".into(),
                fields: vec![("x".into(), Type::Float), ("z".into(), Type::Float)],
            },
            TypeDef::Record {
                name: "T".into(),
                fields: vec![
                    ("angular".into(), Type::Record(0)),
                    ("linear".into(), Type::Record(0)),
                ],
            },
            TypeDef::List {
                elem: Type::Float,
                cap: 4,
            },
            TypeDef::Record {
                name: "Bad".into(),
                fields: vec![
                    ("linear".into(), Type::Record(0)),
                    ("w".into(), Type::Float),
                ],
            },
        ]
    }

    #[test]
    fn records_map_by_name_in_any_order() {
        let mut s = Store::new(Vec::new());
        let twist = s.message("geometry_msgs/msg/Twist").unwrap();
        let p = Plan::new(&twist, &[("", Type::Record(1))], &table()).unwrap();
        let Node::Out(0, Conv::Record(slots, 2)) = &p.root else {
            panic!("{:?}", p.root)
        };
        // linear (message field 0) fills record field 1.
        assert_eq!(slots[0].as_ref().unwrap().0, 1);
        assert_eq!(slots[1].as_ref().unwrap().0, 0);
        let Some((_, Conv::Record(v, 2))) = &slots[0] else {
            panic!()
        };
        assert_eq!(v[0], Some((0, Conv::Float)));
        assert_eq!(v[1], None, "y is not in the record");
    }

    #[test]
    fn misfits_are_errors_with_the_path() {
        let mut s = Store::new(Vec::new());
        let twist = s.message("geometry_msgs/msg/Twist").unwrap();
        let e = Plan::new(&twist, &[("", Type::Record(3))], &table()).unwrap_err();
        assert!(e.contains("has no field `w`"), "{e}");
        let e = Plan::new(&twist, &[("linear.q", Type::Float)], &table()).unwrap_err();
        assert!(e.contains("no field `linear.q`"), "{e}");
        let e = Plan::new(&twist, &[("linear.x", Type::Int)], &table()).unwrap_err();
        assert!(e.contains("field `linear.x` of `geometry_msgs/msg/Twist` is float64, the program's value is int"), "{e}");
        let e = Plan::new(&twist, &[("linear", Type::Float)], &table()).unwrap_err();
        assert!(
            e.contains("`linear` of `geometry_msgs/msg/Twist` is geometry_msgs/msg/Vector3"),
            "{e}"
        );
        let e = Plan::new(&twist, &[("linear.x.y", Type::Float)], &table()).unwrap_err();
        assert!(e.contains("only through nested messages"), "{e}");
        let e = Plan::new(
            &twist,
            &[("linear", Type::Record(0)), ("linear.x", Type::Float)],
            &table(),
        )
        .unwrap_err();
        assert!(e.contains("overlaps"), "{e}");
        let e = Plan::new(&twist, &[("linear.x", Type::List(2))], &table()).unwrap_err();
        assert!(e.contains("is float64"), "{e}");
    }

    #[test]
    fn arrays_need_a_list_that_holds_them() {
        let d = crate::iface::test_tree(&[(
            "demo/msg/A.msg",
            "float32[3] three\nfloat32[8] eight\nfloat64[] any\nint32[<=2] two\n",
        )]);
        let mut s = Store::new(vec![d]);
        let a = s.message("demo/A").unwrap();
        let t = table();
        assert!(Plan::new(&a, &[("three", Type::List(2))], &t).is_ok());
        assert!(Plan::new(&a, &[("any", Type::List(2))], &t).is_ok());
        let e = Plan::new(&a, &[("eight", Type::List(2))], &t).unwrap_err();
        assert!(
            e.contains("up to 8 elements; the program's [float; 4] holds 4"),
            "{e}"
        );
        let e = Plan::new(&a, &[("two", Type::List(2))], &t).unwrap_err();
        assert!(e.contains("elements of `two`"), "{e}");
        let e = Plan::new(&a, &[("any", Type::Float)], &t).unwrap_err();
        assert!(e.contains("an array is a list"), "{e}");
    }

    #[test]
    fn the_only_leaf_goes_through_single_fields() {
        let mut s = Store::new(Vec::new());
        assert_eq!(
            only_leaf(&s.message("std_msgs/Float64").unwrap()).as_deref(),
            Some("data")
        );
        assert_eq!(only_leaf(&s.message("geometry_msgs/Twist").unwrap()), None);
    }

    #[test]
    fn enums_take_their_values_from_the_constants_named_for_them() {
        let d = crate::iface::test_tree(&[(
            "demo/msg/B.msg",
            "uint8 STATUS_UNKNOWN=0\nuint8 STATUS_NOT_CHARGING=3\nuint8 STATUS_FULL=4\nuint8 FULL=9\nuint8 status\nint8 plain\n",
        )]);
        let mut s = Store::new(vec![d]);
        let b = s.message("demo/B").unwrap();
        let e = |vs: &[&str]| TypeDef::Enum {
            name: "S".into(),
            variants: vs.iter().map(|v| (*v).to_owned()).collect(),
        };
        // The field's own prefix wins over the bare name (FULL = 9).
        let t = [e(&["Unknown", "NotCharging", "Full"])];
        let p = Plan::new(&b, &[("status", Type::Enum(0))], &t).unwrap();
        let Node::Fields(f) = &p.root else { panic!() };
        assert_eq!(f[0], Node::Out(0, Conv::Enum(vec![0, 3, 4].into())));
        let payload = [0, 1, 0, 0, 3, 0];
        let got = crate::cdr::decode(&p, &payload).unwrap();
        assert_eq!(got, vec![Value::Int(1)], "3 is NotCharging, variant 1");
        assert_eq!(crate::cdr::encode(&p, &got).unwrap(), payload);
        let bad = crate::cdr::decode(&p, &[0, 1, 0, 0, 2, 0]).unwrap_err();
        assert!(
            bad.to_string()
                .contains("2 is none of the program's enum variants"),
            "{bad}"
        );
        // No variant named by a constant: the variant's number.
        let t = [e(&["A", "B"])];
        let p = Plan::new(&b, &[("plain", Type::Enum(0))], &t).unwrap();
        let Node::Fields(f) = &p.root else { panic!() };
        assert_eq!(f[1], Node::Out(0, Conv::Enum(vec![0, 1].into())));
        // Some named and some not is an error that lists the constants.
        let t = [e(&["Unknown", "Charging"])];
        let err = Plan::new(&b, &[("status", Type::Enum(0))], &t).unwrap_err();
        assert!(
            err.contains("`Charging` has none (`STATUS_CHARGING` or `CHARGING`"),
            "{err}"
        );
        assert!(err.contains("STATUS_NOT_CHARGING"), "{err}");
    }
}
