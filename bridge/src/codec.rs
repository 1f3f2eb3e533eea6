//! Payloads to values and back, for each [`Codec`]: a message's leaves in
//! CDR or as a JSON object, or plain JSON values. One place decides what a
//! payload means, for live topics, bags and the tests alike.

use crate::binding::Codec;
use crate::cdr;
use crate::msg::{Msg, Prim};
use rpl_bytecode::{Type, Value};
use serde_json::{json, Map, Value as Json};

/// The values of a payload: every leaf of the message, or for plain JSON
/// the values themselves (`want` gives their types).
///
/// # Errors
/// What is wrong with the payload, and where.
pub fn decode(codec: Codec, payload: &[u8], want: &[Type]) -> Result<Vec<Value>, String> {
    match codec {
        Codec::Cdr(m) => cdr::decode(m, payload).map_err(|e| e.to_string()),
        Codec::Json(m) => {
            let j = parse(payload)?;
            m.leaves()
                .iter()
                .map(|l| {
                    let mut at = &j;
                    for part in l.path.split('.') {
                        at = at
                            .get(part)
                            .ok_or_else(|| format!("JSON: no field `{}`", l.path))?;
                    }
                    from_json(at, l.prim.rpl_type()).map_err(|e| format!("JSON `{}`: {e}", l.path))
                })
                .collect()
        }
        Codec::Raw => {
            let j = parse(payload)?;
            match (want, &j) {
                // One value: bare, or as an array of one.
                ([t], Json::Array(a)) if a.len() == 1 => Ok(vec![from_json(&a[0], *t)?]),
                ([t], Json::Array(_)) => Err(format!("JSON: expected one {t} value, got an array")),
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

/// A payload of `values` (every leaf, or the plain values).
pub fn encode(codec: Codec, values: &[Value], types: &[Type]) -> Vec<u8> {
    match codec {
        Codec::Cdr(m) => cdr::encode(m, values),
        Codec::Json(m) => message_json(m, values).to_string().into_bytes(),
        Codec::Raw => match values {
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
        .into_bytes(),
    }
}

/// The message `m` with `values` at its leaves, as JSON.
pub fn message_json(m: &Msg, values: &[Value]) -> Json {
    let mut root = Map::new();
    for (l, v) in m.leaves().iter().zip(values) {
        let mut at = &mut root;
        let parts: Vec<&str> = l.path.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            at = at
                .entry((*part).to_owned())
                .or_insert_with(|| Json::Object(Map::new()))
                .as_object_mut()
                .expect("built here as an object");
        }
        at.insert(
            parts[parts.len() - 1].to_owned(),
            to_json(v, l.prim.rpl_type()),
        );
    }
    Json::Object(root)
}

/// The values at leaves `at` of a decoded payload, in order (an event's
/// values, or a sensor's one).
///
/// # Errors
/// A leaf the payload does not have.
pub fn pick(values: &[Value], at: &[Shape]) -> Result<Vec<Value>, String> {
    at.iter().map(|s| s.take(values)).collect()
}

/// A message whose leaves at `at` hold `args`, the others zero.
pub fn fill(m: &Msg, at: &[Shape], args: &[Value]) -> Vec<Value> {
    let mut leaves: Vec<Value> = m.leaves().iter().map(|l| Prim::zero(l.prim)).collect();
    for (s, v) in at.iter().zip(args) {
        s.put(v, &mut leaves);
    }
    leaves
}

/// Where a program value is in a message: one leaf (a scalar), or a record
/// whose fields are parts of the message, in the record's order (a
/// `Pose2D` as `type Pose = { x: float, y: float, theta: float }`, a `Twist`
/// as a record of two `Vector3` records).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Shape {
    /// The leaf at this index of [`Msg::leaves`].
    Leaf(usize),
    /// A record of these parts.
    Record(Vec<Shape>),
}

impl Shape {
    /// The value made from a message's leaves.
    pub fn take(&self, leaves: &[Value]) -> Result<Value, String> {
        match self {
            Shape::Leaf(i) => leaves
                .get(*i)
                .cloned()
                .ok_or_else(|| format!("the payload has no field {i}")),
            Shape::Record(parts) => Ok(Value::record(
                parts
                    .iter()
                    .map(|p| p.take(leaves))
                    .collect::<Result<_, _>>()?,
            )),
        }
    }

    /// Writes `v` into a message's leaves.
    pub fn put(&self, v: &Value, leaves: &mut [Value]) {
        match self {
            Shape::Leaf(i) => {
                if let Some(slot) = leaves.get_mut(*i) {
                    *slot = v.clone();
                }
            }
            Shape::Record(parts) => {
                for (p, x) in parts.iter().zip(v.items().unwrap_or(&[])) {
                    p.put(x, leaves);
                }
            }
        }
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
        // Raw JSON carries scalars only (records go through message types,
        // `Shape`): a raw binding of a composite type fails `from_json` on
        // every message, counted and reported; this arm keeps output total.
        (Value::Agg(a), _) => {
            Json::Array(a.items().iter().map(|v| to_json(v, Type::Int)).collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{BOOL, TWIST};

    #[test]
    fn json_messages_nest_by_path() {
        let v = fill(
            &TWIST,
            &[Shape::Leaf(0), Shape::Leaf(5)],
            &[Value::Float(0.5), Value::Float(-1.0)],
        );
        let bytes = encode(Codec::Json(&TWIST), &v, &[]);
        let j: Json = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(j["linear"]["x"], json!(0.5));
        assert_eq!(j["angular"]["z"], json!(-1.0));
        assert_eq!(j["linear"]["y"], json!(0.0));
        assert_eq!(decode(Codec::Json(&TWIST), &bytes, &[]).unwrap(), v);
        let e = decode(Codec::Json(&BOOL), br#"{"data": 3}"#, &[]).unwrap_err();
        assert!(e.contains("`data`"), "{e}");
    }

    #[test]
    fn raw_json_is_a_value_or_an_array() {
        assert_eq!(
            decode(Codec::Raw, b"0.25", &[Type::Float]).unwrap(),
            [Value::Float(0.25)]
        );
        assert_eq!(
            decode(Codec::Raw, br#"[3, true]"#, &[Type::Int, Type::Bool]).unwrap(),
            [Value::Int(3), Value::Int(1)]
        );
        assert!(decode(Codec::Raw, b"[1]", &[Type::Int, Type::Int]).is_err());
        assert_eq!(
            decode(Codec::Raw, b"[3]", &[Type::Int]).unwrap(),
            [Value::Int(3)]
        );
        assert!(decode(Codec::Raw, b"[3, 4]", &[Type::Int]).is_err());
        assert!(decode(Codec::Raw, b"\"x\"", &[Type::Float]).is_err());
        assert!(decode(Codec::Raw, b"{", &[Type::Float])
            .unwrap_err()
            .contains("not JSON"));
        assert_eq!(encode(Codec::Raw, &[Value::Int(1)], &[Type::Bool]), b"true");
    }
}
