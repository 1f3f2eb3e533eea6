//! Payloads to values and back, for each [`Codec`]: a message in CDR or as
//! a JSON object, through the binding's [`Plan`], or plain JSON values.
//! One place decides what a payload means, for live topics, bags and the
//! tests alike.

use crate::cdr;
use crate::iface::{Arity, Base, Field, FieldType, Literal, MsgType};
use crate::plan::{Conv, Node, Plan};
use rpl_bytecode::{Type, Value};
use serde_json::{json, Value as Json};
use std::sync::Arc;

/// How a binding's payloads are written.
#[derive(Clone, Debug)]
pub enum Codec {
    /// A ROS 2 message in CDR.
    Cdr(Arc<Plan>),
    /// A ROS 2 message as a JSON object (`{"linear": {"x": 0.5, …}}`).
    Json(Arc<Plan>),
    /// Plain JSON: a value, or an array of the values in order, of these
    /// types.
    Raw(Vec<Type>),
}

impl Codec {
    /// The message type, unless the payload is plain JSON.
    pub fn message(&self) -> Option<&Arc<MsgType>> {
        match self {
            Codec::Cdr(p) | Codec::Json(p) => Some(&p.msg),
            Codec::Raw(_) => None,
        }
    }

    /// The binding's values in a payload.
    ///
    /// # Errors
    /// What is wrong with the payload, and where.
    pub fn decode(&self, payload: &[u8]) -> Result<Vec<Value>, String> {
        match self {
            Codec::Cdr(p) => cdr::decode(p, payload).map_err(|e| e.to_string()),
            Codec::Json(p) => {
                let j = parse(payload)?;
                let mut outs = vec![None; p.len()];
                json_msg(&p.msg, &p.root, &j, "", &mut outs)?;
                Ok(outs
                    .into_iter()
                    .zip(&p.types)
                    .map(|(v, t)| v.unwrap_or_else(|| Value::zero(*t)))
                    .collect())
            }
            Codec::Raw(want) => {
                let j = parse(payload)?;
                match (want.as_slice(), &j) {
                    // One value: bare, or as an array of one.
                    ([t], Json::Array(a)) if a.len() == 1 => Ok(vec![from_json(&a[0], *t)?]),
                    ([t], Json::Array(_)) => {
                        Err(format!("JSON: expected one {t} value, got an array"))
                    }
                    ([t], _) => Ok(vec![from_json(&j, *t)?]),
                    (_, Json::Array(a)) if a.len() == want.len() => {
                        a.iter().zip(want).map(|(v, t)| from_json(v, *t)).collect()
                    }
                    ([], Json::Null) => Ok(Vec::new()),
                    _ => Err(format!("JSON: expected an array of {} values", want.len())),
                }
            }
        }
    }

    /// A payload of the binding's `values`.
    ///
    /// # Errors
    /// A value the message's field cannot carry (CDR), with the field.
    pub fn encode(&self, values: &[Value]) -> Result<Vec<u8>, String> {
        match self {
            Codec::Cdr(p) => cdr::encode(p, values).map_err(|e| e.to_string()),
            Codec::Json(p) => Ok(message_json(p, values).to_string().into_bytes()),
            Codec::Raw(types) => Ok(match values {
                [one] => to_json(one, types.first().copied().unwrap_or(Type::Int)),
                _ => Json::Array(
                    values
                        .iter()
                        .zip(types)
                        .map(|(v, t)| to_json(v, *t))
                        .collect(),
                ),
            }
            .to_string()
            .into_bytes()),
        }
    }
}

/// The message of `plan` with `values` where the plan names them and
/// defaults elsewhere, as JSON.
pub fn message_json(plan: &Plan, values: &[Value]) -> Json {
    json_of_msg(&plan.msg, &plan.root, values)
}

fn json_of_msg(m: &MsgType, node: &Node, values: &[Value]) -> Json {
    match node {
        Node::Skip => default_msg(m),
        Node::Out(i, conv) => values
            .get(*i)
            .map_or(Json::Null, |v| json_of_msg_value(m, conv, v)),
        Node::Fields(nodes) => Json::Object(
            m.fields
                .iter()
                .zip(nodes)
                .map(|(f, n)| {
                    let j = match (n, &f.ty.base) {
                        (Node::Skip, _) => default_field(f),
                        (Node::Out(i, conv), _) => values
                            .get(*i)
                            .map_or(Json::Null, |v| json_of_value(&f.ty, conv, v)),
                        (Node::Fields(_), Base::Msg(sub)) => json_of_msg(sub, n, values),
                        (Node::Fields(_), _) => Json::Null,
                    };
                    (f.name.clone(), j)
                })
                .collect(),
        ),
    }
}

fn json_of_value(ft: &FieldType, conv: &Conv, v: &Value) -> Json {
    match (ft.arity, conv) {
        (Arity::One, _) => json_of_elem(&ft.base, conv, v),
        (_, Conv::List(ec, _)) => Json::Array(
            v.items()
                .unwrap_or(&[])
                .iter()
                .map(|x| json_of_elem(&ft.base, ec, x))
                .collect(),
        ),
        _ => Json::Null,
    }
}

fn json_of_elem(base: &Base, conv: &Conv, v: &Value) -> Json {
    match (base, conv, v) {
        (Base::Msg(m), _, _) => json_of_msg_value(m, conv, v),
        (_, Conv::Bool, Value::Int(i)) => json!(*i != 0),
        (_, Conv::Enum(values), Value::Int(i)) => {
            json!(usize::try_from(*i).ok().and_then(|v| values.get(v)))
        }
        _ => to_json(v, Type::Int),
    }
}

fn json_of_msg_value(m: &MsgType, conv: &Conv, v: &Value) -> Json {
    match (conv, v) {
        (Conv::Duration, Value::Int(us)) => {
            json!({"sec": us.div_euclid(1_000_000), "nanosec": us.rem_euclid(1_000_000) * 1000})
        }
        (Conv::Record(slots, _), _) => {
            let items = v.items().unwrap_or(&[]);
            Json::Object(
                m.fields
                    .iter()
                    .zip(slots)
                    .map(|(f, s)| {
                        let j = match s {
                            Some((pos, c)) => items
                                .get(*pos)
                                .map_or(Json::Null, |x| json_of_value(&f.ty, c, x)),
                            None => default_field(f),
                        };
                        (f.name.clone(), j)
                    })
                    .collect(),
            )
        }
        _ => Json::Null,
    }
}

fn default_msg(m: &MsgType) -> Json {
    Json::Object(
        m.fields
            .iter()
            .map(|f| (f.name.clone(), default_field(f)))
            .collect(),
    )
}

fn default_field(f: &Field) -> Json {
    if let Some(d) = &f.default {
        return literal_json(d);
    }
    let zero = || match &f.ty.base {
        Base::Prim(p) if p.is_float() => json!(0.0),
        Base::Prim(crate::iface::Prim::Bool) => json!(false),
        Base::Prim(_) => json!(0),
        Base::String { .. } => json!(""),
        Base::Msg(m) => default_msg(m),
    };
    match f.ty.arity {
        Arity::One => zero(),
        Arity::Array(n) => Json::Array((0..n).map(|_| zero()).collect()),
        Arity::Bounded(_) | Arity::Seq => Json::Array(Vec::new()),
    }
}

fn literal_json(l: &Literal) -> Json {
    match l {
        Literal::Bool(b) => json!(b),
        Literal::Int(i) => i64::try_from(*i).map_or_else(|_| json!(*i as u64), |i| json!(i)),
        Literal::Float(x) => json!(x),
        Literal::Str(s) => json!(s),
        Literal::List(items) => Json::Array(items.iter().map(literal_json).collect()),
    }
}

fn json_msg(
    m: &MsgType,
    node: &Node,
    j: &Json,
    path: &str,
    outs: &mut [Option<Value>],
) -> Result<(), String> {
    match node {
        Node::Skip => Ok(()),
        Node::Out(i, conv) => {
            outs[*i] = Some(json_msg_value(m, conv, j, path)?);
            Ok(())
        }
        Node::Fields(nodes) => {
            for (f, n) in m.fields.iter().zip(nodes) {
                if *n == Node::Skip {
                    continue;
                }
                let sub = join(path, &f.name);
                let at = j
                    .get(&f.name)
                    .ok_or_else(|| format!("JSON: no field `{sub}`"))?;
                match (n, &f.ty.base) {
                    (Node::Out(i, conv), _) => outs[*i] = Some(json_value(&f.ty, conv, at, &sub)?),
                    (Node::Fields(_), Base::Msg(sm)) => json_msg(sm, n, at, &sub, outs)?,
                    _ => return Err(format!("JSON `{sub}`: not a message")),
                }
            }
            Ok(())
        }
    }
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_owned()
    } else {
        format!("{path}.{name}")
    }
}

fn json_value(ft: &FieldType, conv: &Conv, j: &Json, path: &str) -> Result<Value, String> {
    match (ft.arity, conv) {
        (Arity::One, _) => json_elem(&ft.base, conv, j, path),
        (_, Conv::List(ec, cap)) => {
            let a = j
                .as_array()
                .ok_or_else(|| format!("JSON `{path}`: expected an array"))?;
            if a.len() > usize::from(*cap) {
                return Err(format!(
                    "JSON `{path}`: {} elements; the program's list holds {cap}",
                    a.len()
                ));
            }
            let items = a
                .iter()
                .map(|x| json_elem(&ft.base, ec, x, path))
                .collect::<Result<_, _>>()?;
            Ok(Value::list(items, *cap))
        }
        _ => Err(format!(
            "JSON `{path}`: the plan reads an array as one value"
        )),
    }
}

fn json_elem(base: &Base, conv: &Conv, j: &Json, path: &str) -> Result<Value, String> {
    let ty = match (base, conv) {
        (Base::Msg(m), _) => return json_msg_value(m, conv, j, path),
        (_, Conv::Bool) => Type::Bool,
        (_, Conv::Int | Conv::Enum(_)) => Type::Int,
        (_, Conv::Float) => Type::Float,
        _ => Type::String,
    };
    let v = from_json(j, ty).map_err(|e| format!("JSON `{path}`: {e}"))?;
    if let (Conv::Enum(values), Value::Int(i)) = (conv, &v) {
        return match values.iter().position(|x| x == i) {
            Some(variant) => Ok(Value::Int(variant as i64)),
            None => Err(format!(
                "JSON `{path}`: {i} is none of the program's enum variants (their values: {values:?})"
            )),
        };
    }
    Ok(v)
}

fn json_msg_value(m: &MsgType, conv: &Conv, j: &Json, path: &str) -> Result<Value, String> {
    match conv {
        Conv::Duration => {
            let part = |k: &str| {
                j.get(k)
                    .and_then(Json::as_i64)
                    .ok_or_else(|| format!("JSON `{}`: a whole number expected", join(path, k)))
            };
            let (sec, nanosec) = (part("sec")?, part("nanosec")?);
            sec.checked_mul(1_000_000)
                .and_then(|s| s.checked_add(nanosec / 1000))
                .map(Value::Int)
                .ok_or_else(|| format!("JSON `{path}`: out of a duration's range"))
        }
        Conv::Record(slots, len) => {
            let mut items = vec![Value::Int(0); *len];
            for (f, s) in m.fields.iter().zip(slots) {
                if let Some((pos, c)) = s {
                    let sub = join(path, &f.name);
                    let at = j
                        .get(&f.name)
                        .ok_or_else(|| format!("JSON: no field `{sub}`"))?;
                    items[*pos] = json_value(&f.ty, c, at, &sub)?;
                }
            }
            Ok(Value::record(items))
        }
        _ => Err(format!("JSON `{path}`: a message read as a scalar")),
    }
}

fn parse(payload: &[u8]) -> Result<Json, String> {
    serde_json::from_slice(payload).map_err(|e| format!("not JSON: {e}"))
}

/// A JSON value as an RPL value of type `t`.
pub fn from_json(j: &Json, t: Type) -> Result<Value, String> {
    match (t, j) {
        (Type::Bool, Json::Bool(b)) => Ok(Value::Int(i64::from(*b))),
        (Type::Int | Type::Duration, Json::Number(n)) => n
            .as_i64()
            .map(Value::Int)
            .ok_or_else(|| format!("{n} is not a whole number in range")),
        (Type::Float, Json::Number(n)) => n
            .as_f64()
            .map(Value::Float)
            .ok_or_else(|| format!("{n} is not a float")),
        (Type::String, Json::String(s)) => Ok(Value::from(s.as_str())),
        (Type::String, other) => Ok(Value::from(other.to_string().as_str())),
        _ if t.def().is_some() => Err(format!(
            "a {t} value: raw JSON carries scalars only (give the binding a message `type` for a record)"
        )),
        _ => Err(format!("expected {} {t} value, got {j}", if t.to_string().starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" })),
    }
}

/// An RPL value of type `t` as JSON.
pub fn to_json(v: &Value, t: Type) -> Json {
    match (v, t) {
        (Value::Int(i), Type::Bool) => json!(*i != 0),
        (Value::Int(i), _) => json!(i),
        (Value::Float(x), _) => json!(x),
        (Value::Str(s), _) => json!(s.as_str()),
        // Raw JSON carries scalars only (records go through message types):
        // a raw binding of a composite type fails `from_json` on every
        // message, counted and reported; this arm keeps output total.
        (Value::Agg(a), _) => {
            Json::Array(a.items().iter().map(|v| to_json(v, Type::Int)).collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iface::Store;

    #[test]
    fn json_messages_nest_by_path() {
        let mut s = Store::new(Vec::new());
        let twist = s.message("geometry_msgs/msg/Twist").unwrap();
        let p = Arc::new(
            Plan::new(
                &twist,
                &[("linear.x", Type::Float), ("angular.z", Type::Float)],
                &[],
            )
            .unwrap(),
        );
        let c = Codec::Json(p);
        let v = [Value::Float(0.5), Value::Float(-1.0)];
        let bytes = c.encode(&v).unwrap();
        let j: Json = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(j["linear"]["x"], json!(0.5));
        assert_eq!(j["angular"]["z"], json!(-1.0));
        assert_eq!(j["linear"]["y"], json!(0.0));
        assert_eq!(c.decode(&bytes).unwrap(), v);
        let b = s.message("std_msgs/msg/Bool").unwrap();
        let c = Codec::Json(Arc::new(
            Plan::new(&b, &[("data", Type::Bool)], &[]).unwrap(),
        ));
        let e = c.decode(br#"{"data": 3}"#).unwrap_err();
        assert!(e.contains("`data`"), "{e}");
    }

    #[test]
    fn raw_json_is_a_value_or_an_array() {
        let raw = |t: &[Type]| Codec::Raw(t.to_vec());
        assert_eq!(
            raw(&[Type::Float]).decode(b"0.25").unwrap(),
            [Value::Float(0.25)]
        );
        assert_eq!(
            raw(&[Type::Int, Type::Bool])
                .decode(br#"[3, true]"#)
                .unwrap(),
            [Value::Int(3), Value::Int(1)]
        );
        assert!(raw(&[Type::Int, Type::Int]).decode(b"[1]").is_err());
        assert_eq!(raw(&[Type::Int]).decode(b"[3]").unwrap(), [Value::Int(3)]);
        assert!(raw(&[Type::Int]).decode(b"[3, 4]").is_err());
        assert!(raw(&[Type::Float]).decode(b"\"x\"").is_err());
        assert!(raw(&[Type::Float])
            .decode(b"{")
            .unwrap_err()
            .contains("not JSON"));
        assert_eq!(
            raw(&[Type::Bool]).encode(&[Value::Int(1)]).unwrap(),
            b"true"
        );
    }
}
