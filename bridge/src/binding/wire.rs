//! What a binding's `type` and `encoding` make of a payload: the wire form,
//! the message's plan and the paths its values come from.

use super::*;

/// What a binding's type says a payload is, before the plan is made.
pub(super) enum Wire {
    Cdr(Arc<MsgType>),
    Json(Arc<MsgType>),
    Raw,
}

impl Wire {
    pub(super) fn codec(
        &self,
        plan: impl FnOnce(&Arc<MsgType>) -> Result<Plan, BindError>,
        raw: &[Type],
    ) -> Result<Codec, BindError> {
        Ok(match self {
            Wire::Cdr(m) => Codec::Cdr(Arc::new(plan(m)?)),
            Wire::Json(m) => Codec::Json(Arc::new(plan(m)?)),
            Wire::Raw => Codec::Raw(raw.to_vec()),
        })
    }
}

pub(super) fn message_type(
    c: &mut Ctx,
    key: &str,
    at: usize,
    name: &str,
) -> Result<Arc<MsgType>, BindError> {
    c.store
        .message(name)
        .map_err(|e| c.err(at, key, format!("message type `{name}`: {e}")))
}

pub(super) fn wire_for(
    c: &mut Ctx,
    protocol: Protocol,
    encoding: Option<(String, usize, String)>,
    ty: Option<(String, usize, String)>,
    key_at: (&str, usize),
) -> Result<Wire, BindError> {
    let msg = match &ty {
        None => None,
        Some((key, at, name)) => Some(message_type(c, key, *at, name)?),
    };
    match (protocol, encoding.as_ref().map(|e| e.2.as_str()), msg) {
        (Protocol::Ros2, None | Some("cdr"), Some(m)) => Ok(Wire::Cdr(m)),
        (Protocol::Ros2, None | Some("cdr"), None) => Err(c.err(
            key_at.1,
            &format!("{}.type", key_at.0),
            "is missing (a ROS 2 topic has a message type)",
        )),
        (Protocol::Ros2, Some(_), _) | (Protocol::Zenoh, Some("cdr"), None) => {
            let (key, at, e) = encoding
                .as_ref()
                .map(|e| (e.0.as_str(), e.1, e.2.as_str()))
                .unwrap_or(("", 0, ""));
            Err(c.err(
                at,
                key,
                format!("encoding `{e}` needs protocol = \"zenoh\" and, for cdr, a `type`"),
            ))
        }
        (Protocol::Zenoh, Some("cdr"), Some(m)) => Ok(Wire::Cdr(m)),
        (Protocol::Zenoh, None | Some("json"), Some(m)) => Ok(Wire::Json(m)),
        (Protocol::Zenoh, None | Some("json"), None) => Ok(Wire::Raw),
        (Protocol::Zenoh, Some(e), _) => {
            let (key, at) = encoding
                .as_ref()
                .map(|x| (x.0.clone(), x.1))
                .unwrap_or_default();
            Err(c.err(at, &key, format!("unknown encoding `{e}` (cdr or json)")))
        }
    }
}

/// The plan for `targets` in `m`, its errors at `key`.
pub(super) fn plan_of(
    c: &Ctx,
    key: &str,
    at: usize,
    m: &Arc<MsgType>,
    targets: &[(&str, Type)],
    types: &[TypeDef],
) -> Result<Plan, BindError> {
    Plan::new(m, targets, types).map_err(|e| c.err(at, key, e))
}

/// The paths for `want` values in `m`: named by `args`, or, when absent,
/// the whole message for one record, or the message's only primitive for
/// one scalar. Returns the paths and where to report a misfit.
pub(super) fn paths_for(
    c: &Ctx,
    k: &mut Keys,
    m: &MsgType,
    want: &[Type],
) -> Result<(Vec<String>, String, usize), BindError> {
    paths_at(c, k, "args", m, want)
}

/// The field paths that `key` lists, one per value of `want`; without the
/// key, the whole message for one record, or its only leaf for one scalar.
pub(super) fn paths_at(
    c: &Ctx,
    k: &mut Keys,
    name: &str,
    m: &MsgType,
    want: &[Type],
) -> Result<(Vec<String>, String, usize), BindError> {
    match k.strs(c, name)? {
        Some((key, at, paths)) => {
            if paths.len() != want.len() {
                return Err(c.err(
                    at,
                    &key,
                    format!(
                        "names {} fields, the program has {} values",
                        paths.len(),
                        want.len()
                    ),
                ));
            }
            Ok((paths, key, at))
        }
        None => {
            let (key, at) = k.type_at.clone().unwrap_or((k.key(name), k.at));
            match want {
                [] => Ok((Vec::new(), key, at)),
                [t] if t.def().is_some() => Ok((vec![String::new()], key, at)),
                [_] => match only_leaf(m) {
                    Some(p) => Ok((vec![p], key, at)),
                    None => Err(c.err(
                        k.at,
                        &k.key(name),
                        format!(
                            "is missing: say which field of `{}` carries the value (its fields: {})",
                            m.name,
                            m.field_names()
                        ),
                    )),
                },
                _ => Err(c.err(
                    k.at,
                    &k.key(name),
                    format!(
                        "is missing: say which fields of `{}` carry the {} values",
                        m.name,
                        want.len()
                    ),
                )),
            }
        }
    }
}

/// The codec for values `want` named by `args` (events, publishes).
pub(super) fn args_codec(
    c: &mut Ctx,
    k: &mut Keys,
    wire: &Wire,
    want: &[Type],
    types: &[TypeDef],
) -> Result<Codec, BindError> {
    let paths = match wire {
        Wire::Cdr(m) | Wire::Json(m) => Some(paths_for(c, k, m, want)?),
        Wire::Raw => None,
    };
    wire.codec(
        |m| {
            let (paths, key, at) = paths.expect("a message wire has paths");
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(want.iter().copied())
                .collect();
            plan_of(c, &key, at, m, &targets, types)
        },
        want,
    )
}
