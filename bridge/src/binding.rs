//! The binding file: how a program's sensors, events and externs map onto
//! the robot's topics and services, and how to reach it. Everything is
//! checked against the program before anything connects; every error names
//! the file, the key and its line. The format is `docs/ros2.md`'s
//! "Binding file" section.

use crate::codec::Shape;
use crate::msg::{self, Msg, Prim, Srv};
use rpl_bytecode::{Module, Type, TypeDef, Value};
use std::fmt;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// A problem in a binding file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BindError {
    /// The file, as named on the command line.
    pub file: String,
    /// The 1-based line of the key.
    pub line: usize,
    /// The dotted key (`sensors.battery.type`).
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for BindError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        } else {
            write!(
                f,
                "{}:{}: `{}`: {}",
                self.file, self.line, self.key, self.message
            )
        }
    }
}

impl std::error::Error for BindError {}

/// How the session joins the network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// A peer: talks to other peers directly, and to routers.
    Peer,
    /// A client of one router.
    Client,
}

/// Which conventions topics follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    /// ROS 2 over rmw_zenoh: key expressions with domain, type and hash,
    /// CDR payloads, liveliness tokens.
    Ros2,
    /// Plain zenoh: topics are key expressions as written.
    Zenoh,
}

/// How a payload is written.
#[derive(Clone, Copy, Debug)]
pub enum Codec {
    /// A ROS 2 message in CDR.
    Cdr(&'static Msg),
    /// A ROS 2 message as a JSON object (`{"linear": {"x": 0.5, …}}`).
    Json(&'static Msg),
    /// Plain JSON: a value, or an array of the values in order.
    Raw,
}

impl Codec {
    /// The message type, unless the payload is plain JSON.
    pub fn message(self) -> Option<&'static Msg> {
        match self {
            Codec::Cdr(m) | Codec::Json(m) => Some(m),
            Codec::Raw => None,
        }
    }
}

/// The session settings (`[session]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    /// `mode`: `peer` (default) or `client`.
    pub mode: Mode,
    /// `connect`: endpoints to connect to (`tcp/127.0.0.1:7447`).
    pub connect: Vec<String>,
    /// `listen`: endpoints to listen on.
    pub listen: Vec<String>,
    /// `scouting`: zenoh's multicast scouting. Off unless a user opts in,
    /// so that nothing leaves the machine by default.
    pub scouting: bool,
    /// `protocol`: `ros2` (default) or `zenoh`.
    pub protocol: Protocol,
    /// `domain`: the ROS domain id (default 0).
    pub domain: u32,
    /// `namespace`: the ROS namespace (default none), e.g. `/robot1`.
    pub namespace: String,
    /// `node`: the ROS node name (default `rpl`).
    pub node: String,
}

/// A sensor fed from a topic.
#[derive(Clone, Debug)]
pub struct SensorBinding {
    /// The sensor, by index.
    pub sensor: u32,
    /// The topic (ROS 2) or key expression (zenoh).
    pub topic: String,
    /// The payload.
    pub codec: Codec,
    /// Where the value is in the message (leaf 0 for raw JSON).
    pub leaf: Shape,
    /// The value before the first message (`initial`), if any.
    pub initial: Option<Value>,
}

/// An event raised by each message on a topic.
#[derive(Clone, Debug)]
pub struct EventBinding {
    /// The event, by index.
    pub event: u32,
    /// The topic.
    pub topic: String,
    /// The payload.
    pub codec: Codec,
    /// Where each event value is, in order.
    pub args: Vec<Shape>,
}

/// A sync extern that publishes a message per call.
#[derive(Clone, Debug)]
pub struct PublishBinding {
    /// The extern, by index.
    pub ext: u32,
    /// The topic.
    pub topic: String,
    /// The payload.
    pub codec: Codec,
    /// Where each parameter goes, in order (other leaves are zero).
    pub args: Vec<Shape>,
}

/// An async extern served by request/reply.
#[derive(Clone, Debug)]
pub struct CallBinding {
    /// The extern, by index.
    pub ext: u32,
    /// The service (ROS 2) or key expression of the queryable (zenoh).
    pub service: String,
    /// The service type (`None`: raw JSON both ways).
    pub srv: Option<&'static Srv>,
    /// Whether the request and reply are CDR (ROS 2) or JSON.
    pub cdr: bool,
    /// Where each parameter goes in the request, in order.
    pub args: Vec<Shape>,
    /// The reply leaf that is the call's result (`None` for unit, or raw).
    pub result: Option<usize>,
    /// A reply not in by then fails the call.
    pub timeout_ms: u64,
    /// Where cancel, pause and resume notices go, if anywhere.
    pub control: Option<String>,
}

/// A binding file, checked against a program.
#[derive(Clone, Debug)]
pub struct Binding {
    /// The file's name, for messages.
    pub file: String,
    /// `[session]`.
    pub session: Session,
    /// `[sensors.NAME]`.
    pub sensors: Vec<SensorBinding>,
    /// `[events.NAME]`.
    pub events: Vec<EventBinding>,
    /// `[externs.NAME]` of sync externs.
    pub publishes: Vec<PublishBinding>,
    /// `[externs.NAME]` of async externs.
    pub calls: Vec<CallBinding>,
}

/// The default reply timeout of an async call.
pub const DEFAULT_TIMEOUT_MS: u64 = 30_000;

type Table<'i> = DeTable<'i>;

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, at: usize, key: &str, message: impl Into<String>) -> BindError {
        BindError {
            file: self.file.to_owned(),
            line: self.text[..at.min(self.text.len())].matches('\n').count() + 1,
            key: key.to_owned(),
            message: message.into(),
        }
    }
}

/// One table's keys, each taken at most once; what is left is unknown.
struct Keys<'t, 'i> {
    path: String,
    at: usize,
    /// Where `type` was, once taken: a field implied by the type is
    /// reported there.
    type_at: Option<(String, usize)>,
    entries: Vec<(
        &'t Spanned<std::borrow::Cow<'i, str>>,
        &'t Spanned<DeValue<'i>>,
    )>,
    /// The keys this table may have, as [`Keys::known`] checked them.
    known: &'static [&'static str],
}

impl<'t, 'i> Keys<'t, 'i> {
    fn new(path: &str, at: usize, t: &'t Table<'i>) -> Self {
        Keys {
            path: path.to_owned(),
            at,
            type_at: None,
            entries: t.iter().collect(),
            known: &[],
        }
    }

    fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_owned()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    fn take(&mut self, k: &str) -> Option<(String, &'t Spanned<DeValue<'i>>)> {
        let i = self.entries.iter().position(|(n, _)| n.get_ref() == k)?;
        let (_, v) = self.entries.remove(i);
        Some((self.key(k), v))
    }

    fn str(&mut self, c: &Ctx, k: &str) -> Result<Option<(String, usize, String)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::String(s) => {
                    if k == "type" {
                        self.type_at = Some((key.clone(), v.span().start));
                    }
                    Ok(Some((key, v.span().start, s.to_string())))
                }
                _ => Err(c.err(v.span().start, &key, "must be a string")),
            },
        }
    }

    fn need_str(&mut self, c: &Ctx, k: &str) -> Result<(String, usize, String), BindError> {
        self.str(c, k)?
            .ok_or_else(|| c.err(self.at, &self.key(k), "is missing"))
    }

    fn int(&mut self, c: &Ctx, k: &str) -> Result<Option<(usize, i64)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                    .map(|n| Some((v.span().start, n)))
                    .map_err(|_| c.err(v.span().start, &key, "is out of range")),
                _ => Err(c.err(v.span().start, &key, "must be a whole number")),
            },
        }
    }

    fn bool(&mut self, c: &Ctx, k: &str) -> Result<Option<bool>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::Boolean(b) => Ok(Some(*b)),
                _ => Err(c.err(v.span().start, &key, "must be true or false")),
            },
        }
    }

    fn strs(
        &mut self,
        c: &Ctx,
        k: &str,
    ) -> Result<Option<(String, usize, Vec<String>)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => {
                let DeValue::Array(a) = v.get_ref() else {
                    return Err(c.err(v.span().start, &key, "must be an array of strings"));
                };
                let mut out = Vec::new();
                for x in a {
                    match x.get_ref() {
                        DeValue::String(s) => out.push(s.to_string()),
                        _ => {
                            return Err(c.err(x.span().start, &key, "must be an array of strings"))
                        }
                    }
                }
                Ok(Some((key, v.span().start, out)))
            }
        }
    }

    /// Refuses a key that is not in `known` before any key is read, so a
    /// misspelt key is reported as itself, not as the key it stands for
    /// being missing.
    fn known(&mut self, c: &Ctx, known: &'static [&'static str]) -> Result<(), BindError> {
        self.known = known;
        match self
            .entries
            .iter()
            .find(|(k, _)| !known.contains(&k.get_ref().as_ref()))
        {
            None => Ok(()),
            Some((k, _)) => Err(c.err(
                k.span().start,
                &self.key(k.get_ref()),
                format!("unknown key (known here: {})", known.join(", ")),
            )),
        }
    }

    fn done(self, c: &Ctx) -> Result<(), BindError> {
        let known = self.known;
        match self.entries.first() {
            None => Ok(()),
            Some((k, _)) => Err(c.err(
                k.span().start,
                &self.key(k.get_ref()),
                format!("unknown key (known here: {})", known.join(", ")),
            )),
        }
    }
}

fn table<'t, 'i>(
    c: &Ctx,
    key: &str,
    v: &'t Spanned<DeValue<'i>>,
) -> Result<&'t Table<'i>, BindError> {
    match v.get_ref() {
        DeValue::Table(t) => Ok(t),
        _ => Err(c.err(v.span().start, key, "must be a table")),
    }
}

fn codec_for(
    c: &Ctx,
    protocol: Protocol,
    encoding: Option<(String, usize, String)>,
    ty: Option<(String, usize, String)>,
    key_at: (&str, usize),
) -> Result<Codec, BindError> {
    let msg = match &ty {
        None => None,
        Some((key, at, name)) => Some(msg::message(name).ok_or_else(|| {
            let known: Vec<&str> = msg::MESSAGES.iter().map(|m| m.name).collect();
            c.err(
                *at,
                key,
                format!(
                    "unknown message type `{name}` (known: {})",
                    known.join(", ")
                ),
            )
        })?),
    };
    match (protocol, encoding.as_ref().map(|e| e.2.as_str()), msg) {
        (Protocol::Ros2, None | Some("cdr"), Some(m)) => Ok(Codec::Cdr(m)),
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
        (Protocol::Zenoh, Some("cdr"), Some(m)) => Ok(Codec::Cdr(m)),
        (Protocol::Zenoh, None | Some("json"), Some(m)) => Ok(Codec::Json(m)),
        (Protocol::Zenoh, None | Some("json"), None) => Ok(Codec::Raw),
        (Protocol::Zenoh, Some(e), _) => {
            let (key, at) = encoding
                .as_ref()
                .map(|x| (x.0.clone(), x.1))
                .unwrap_or_default();
            Err(c.err(at, &key, format!("unknown encoding `{e}` (cdr or json)")))
        }
    }
}

/// The leaf at `path` of `m`, of RPL type `want`.
fn leaf_of(
    c: &Ctx,
    key: &str,
    at: usize,
    m: &Msg,
    path: &str,
    want: Type,
) -> Result<usize, BindError> {
    let (i, prim) = m.leaf(path).ok_or_else(|| {
        let known: Vec<String> = m.leaves().into_iter().map(|l| l.path).collect();
        c.err(
            at,
            key,
            format!(
                "`{}` has no field `{path}` (fields: {})",
                m.name,
                known.join(", ")
            ),
        )
    })?;
    if prim.rpl_type() != want {
        return Err(c.err(
            at,
            key,
            format!(
                "field `{path}` of `{}` is {} ({:?}), the program's value is {}",
                m.name,
                prim.rpl_type(),
                prim,
                want
            ),
        ));
    }
    Ok(i)
}

/// Where a value of type `want` is in `m` at `path` (`""`: the whole
/// message): a leaf for a scalar; for a record, its fields by name, each a
/// part of the message at `path.field` (fields the record leaves out are
/// not read). Lists and enums have no message form yet.
fn shape_of(
    c: &Ctx,
    key: &str,
    at: usize,
    m: &Msg,
    path: &str,
    want: Type,
    types: &[TypeDef],
) -> Result<Shape, BindError> {
    match (want, want.def().and_then(|i| types.get(i as usize))) {
        (Type::Record(_), Some(TypeDef::Record { fields, .. })) => fields
            .iter()
            .map(|(f, t)| {
                let sub = if path.is_empty() {
                    f.clone()
                } else {
                    format!("{path}.{f}")
                };
                if !matches!(t, Type::Record(_))
                    && m.leaf(&sub).is_none()
                    && !m
                        .leaves()
                        .iter()
                        .any(|l| l.path.starts_with(&format!("{sub}.")))
                {
                    let known: Vec<String> = m.leaves().into_iter().map(|l| l.path).collect();
                    return Err(c.err(
                        at,
                        key,
                        format!(
                            "`{}` has no field `{sub}` for the record's field `{f}` (fields: {})",
                            m.name,
                            known.join(", ")
                        ),
                    ));
                }
                shape_of(c, key, at, m, &sub, *t, types)
            })
            .collect::<Result<_, _>>()
            .map(Shape::Record),
        (Type::List(_) | Type::Enum(_), _) => Err(c.err(
            at,
            key,
            format!(
                "a {} value: lists and enums are not carried by the bridge yet (records are)",
                rpl_bytecode::type_name(types, want)
            ),
        )),
        _ => leaf_of(c, key, at, m, path, want).map(Shape::Leaf),
    }
}

/// The leaves for `want` values: named by `args`, or, when absent, the
/// message's only leaf for one value.
fn leaves_for(
    c: &Ctx,
    k: &mut Keys,
    m: &Msg,
    want: &[Type],
    types: &[TypeDef],
) -> Result<Vec<Shape>, BindError> {
    match k.strs(c, "args")? {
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
            paths
                .iter()
                .zip(want)
                .map(|(p, t)| shape_of(c, &key, at, m, p, *t, types))
                .collect()
        }
        None => {
            let leaves = m.leaves();
            match (want, leaves.as_slice()) {
                ([], _) => Ok(Vec::new()),
                // One record: the whole message (a list or an enum: refused
                // there, with the reason).
                ([t], _) if t.def().is_some() => {
                    let (key, at) = k.type_at.clone().unwrap_or((k.key("args"), k.at));
                    shape_of(c, &key, at, m, "", *t, types).map(|s| vec![s])
                }
                ([t], [only]) => {
                    let (key, at) = k.type_at.clone().unwrap_or((k.key("args"), k.at));
                    leaf_of(c, &key, at, m, &only.path, *t).map(|i| vec![Shape::Leaf(i)])
                }
                _ => Err(c.err(
                    k.at,
                    &k.key("args"),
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

fn value_of(c: &Ctx, key: &str, v: &Spanned<DeValue>, ty: Type) -> Result<Value, BindError> {
    let at = v.span().start;
    match (v.get_ref(), ty) {
        (DeValue::Boolean(b), Type::Bool) => Ok(Value::Int(i64::from(*b))),
        (DeValue::Integer(i), Type::Int) => i64::from_str_radix(i.as_str(), i.radix())
            .map(Value::Int)
            .map_err(|_| c.err(at, key, "is out of range")),
        (DeValue::Float(f), Type::Float) => f
            .as_str()
            .replace('_', "")
            .parse::<f64>()
            .map(Value::Float)
            .map_err(|_| c.err(at, key, "is not a float")),
        (DeValue::Integer(i), Type::Float) => i
            .as_str()
            .replace('_', "")
            .parse::<f64>()
            .map(Value::Float)
            .map_err(|_| c.err(at, key, "is not a float")),
        (DeValue::String(s), Type::String) => Ok(Value::from(s.as_ref())),
        _ => Err(c.err(at, key, format!("must be a {ty} value"))),
    }
}

impl Binding {
    /// Parses `text` (the file `file`) and checks it against `module`.
    ///
    /// # Errors
    /// The first problem, with its line and key.
    pub fn parse(text: &str, file: &str, module: &Module) -> Result<Binding, BindError> {
        let c = Ctx { file, text };
        let root = DeTable::parse(text).map_err(|e| {
            let at = e.span().map_or(0, |s| s.start);
            c.err(at, "", format!("not TOML: {}", e.message()))
        })?;
        let mut top = Keys::new("", 0, root.get_ref());
        top.known(&c, &["session", "sensors", "events", "externs"])?;
        let session = match top.take("session") {
            None => Session::default(),
            Some((key, v)) => parse_session(&c, &key, v.span().start, table(&c, &key, v)?)?,
        };
        let mut b = Binding {
            file: file.to_owned(),
            session,
            sensors: Vec::new(),
            events: Vec::new(),
            publishes: Vec::new(),
            calls: Vec::new(),
        };
        let p = b.session.protocol;
        if let Some((key, v)) = top.take("sensors") {
            for (name, entry) in table(&c, &key, v)? {
                let path = format!("{key}.{}", name.get_ref());
                let at = name.span().start;
                let s = module
                    .sensors
                    .iter()
                    .position(|s| s.name == *name.get_ref())
                    .ok_or_else(|| {
                        c.err(
                            at,
                            &path,
                            format!("the program has no sensor `{}`", name.get_ref()),
                        )
                    })?;
                let ty = module.sensors[s].ty;
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                k.known(&c, &["topic", "type", "field", "encoding", "initial"])?;
                let (_, _, topic) = k.need_str(&c, "topic")?;
                let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                let codec = codec_for(&c, p, enc, typ, (&path, at))?;
                let leaf = match codec {
                    Codec::Raw => {
                        if let Some((key, _)) = k.take("field") {
                            return Err(c.err(at, &key, "needs a message `type`"));
                        }
                        Shape::Leaf(0)
                    }
                    Codec::Cdr(m) | Codec::Json(m) => match k.str(&c, "field")? {
                        Some((key, at, f)) => shape_of(&c, &key, at, m, &f, ty, &module.types)?,
                        None if ty.def().is_some() => {
                            let (key, at) = k.type_at.clone().unwrap_or((k.key("field"), at));
                            shape_of(&c, &key, at, m, "", ty, &module.types)?
                        }
                        None => match m.leaves().as_slice() {
                            [only] => {
                                let (key, at) = k.type_at.clone().unwrap_or((k.key("field"), at));
                                Shape::Leaf(leaf_of(&c, &key, at, m, &only.path, ty)?)
                            }
                            _ => {
                                return Err(c.err(
                                    at,
                                    &k.key("field"),
                                    format!("is missing: `{}` has several fields", m.name),
                                ))
                            }
                        },
                    },
                };
                let initial = match k.take("initial") {
                    None => None,
                    Some((key, v)) => Some(value_of(&c, &key, v, ty)?),
                };
                k.done(&c)?;
                b.sensors.push(SensorBinding {
                    sensor: s as u32,
                    topic,
                    codec,
                    leaf,
                    initial,
                });
            }
        }
        if let Some((key, v)) = top.take("events") {
            for (name, entry) in table(&c, &key, v)? {
                let path = format!("{key}.{}", name.get_ref());
                let at = name.span().start;
                let e = module
                    .event(name.get_ref())
                    .filter(|&e| e != 0)
                    .ok_or_else(|| {
                        c.err(
                            at,
                            &path,
                            format!(
                                "the program has no event `{}` a message can raise",
                                name.get_ref()
                            ),
                        )
                    })?;
                let want: Vec<Type> = module.events[e as usize]
                    .outputs
                    .iter()
                    .map(|o| o.1)
                    .collect();
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                k.known(&c, &["topic", "type", "args", "encoding"])?;
                let (_, _, topic) = k.need_str(&c, "topic")?;
                let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                let codec = codec_for(&c, p, enc, typ, (&path, at))?;
                let args = match codec {
                    Codec::Raw => (0..want.len()).map(Shape::Leaf).collect(),
                    Codec::Cdr(m) | Codec::Json(m) => {
                        leaves_for(&c, &mut k, m, &want, &module.types)?
                    }
                };
                k.done(&c)?;
                b.events.push(EventBinding {
                    event: e,
                    topic,
                    codec,
                    args,
                });
            }
        }
        if let Some((key, v)) = top.take("externs") {
            for (name, entry) in table(&c, &key, v)? {
                let path = format!("{key}.{}", name.get_ref());
                let at = name.span().start;
                let x = module
                    .externs
                    .iter()
                    .position(|x| x.name == *name.get_ref())
                    .ok_or_else(|| {
                        c.err(
                            at,
                            &path,
                            format!("the program has no extern `{}`", name.get_ref()),
                        )
                    })?;
                let def = &module.externs[x];
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                const CALL_KEYS: [&str; 7] = [
                    "service",
                    "type",
                    "args",
                    "result",
                    "timeout_ms",
                    "control",
                    "encoding",
                ];
                const PUBLISH_KEYS: [&str; 4] = ["topic", "type", "args", "encoding"];
                k.known(
                    &c,
                    if def.is_async {
                        &CALL_KEYS
                    } else {
                        &PUBLISH_KEYS
                    },
                )?;
                if def.is_async {
                    b.calls.push(parse_call(
                        &c,
                        &mut k,
                        p,
                        x as u32,
                        &def.params,
                        def.ret,
                        &module.types,
                    )?);
                    k.done(&c)?;
                } else {
                    if def.ret != Type::Unit {
                        return Err(c.err(at, &path, format!("`{}` returns {}; a sync extern bound to a topic publishes and returns nothing", def.name, def.ret)));
                    }
                    let (_, _, topic) = k.need_str(&c, "topic")?;
                    let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                    let codec = codec_for(&c, p, enc, typ, (&path, at))?;
                    let args = match codec {
                        Codec::Raw => (0..def.params.len()).map(Shape::Leaf).collect(),
                        Codec::Cdr(m) | Codec::Json(m) => {
                            leaves_for(&c, &mut k, m, &def.params, &module.types)?
                        }
                    };
                    k.done(&c)?;
                    b.publishes.push(PublishBinding {
                        ext: x as u32,
                        topic,
                        codec,
                        args,
                    });
                }
            }
        }
        top.done(&c)?;
        for (x, def) in module.externs.iter().enumerate() {
            let bound = b.publishes.iter().any(|p| p.ext == x as u32)
                || b.calls.iter().any(|p| p.ext == x as u32);
            if !bound {
                return Err(c.err(
                    text.len(),
                    &format!("externs.{}", def.name),
                    "is missing: every extern the program declares needs a binding in a live run",
                ));
            }
        }
        Ok(b)
    }
}

fn parse_call(
    c: &Ctx,
    k: &mut Keys,
    p: Protocol,
    ext: u32,
    params: &[Type],
    ret: Type,
    types: &[TypeDef],
) -> Result<CallBinding, BindError> {
    let at = k.at;
    let (_, _, service) = k.need_str(c, "service")?;
    let enc = k.str(c, "encoding")?;
    let srv = match k.str(c, "type")? {
        None => None,
        Some((key, at, name)) => Some(msg::service(&name).ok_or_else(|| {
            let known: Vec<&str> = msg::SERVICES.iter().map(|s| s.name).collect();
            c.err(
                at,
                &key,
                format!(
                    "unknown service type `{name}` (known: {})",
                    known.join(", ")
                ),
            )
        })?),
    };
    let cdr = match (p, enc.as_ref().map(|e| e.2.as_str()), srv) {
        (Protocol::Ros2, None | Some("cdr"), Some(_)) => true,
        (Protocol::Ros2, _, None) => {
            return Err(c.err(
                at,
                &k.key("type"),
                "is missing (a ROS 2 service has a service type)",
            ))
        }
        (Protocol::Zenoh, Some("cdr"), Some(_)) => true,
        (Protocol::Zenoh, None | Some("json"), _) => false,
        (_, Some(e), _) => {
            let (key, at) = enc.as_ref().map(|x| (x.0.clone(), x.1)).unwrap_or_default();
            return Err(c.err(at, &key, format!("encoding `{e}` is not possible here (ROS 2: cdr; zenoh: json, or cdr with a `type`)")));
        }
    };
    let (args, result) = match srv {
        None => {
            if let Some((key, _)) = k.take("result") {
                return Err(c.err(at, &key, "needs a service `type`"));
            }
            ((0..params.len()).map(Shape::Leaf).collect(), None)
        }
        Some(s) => {
            let args = leaves_for(c, k, s.request, params, types)?;
            let result = match (k.str(c, "result")?, ret) {
                (None, Type::Unit) => None,
                (Some((key, at, f)), Type::Unit) => {
                    return Err(c.err(
                        at,
                        &key,
                        format!("the extern returns nothing; `{f}` has nowhere to go"),
                    ))
                }
                (Some((key, at, f)), t) => Some(leaf_of(c, &key, at, s.response, &f, t)?),
                (None, t) => match s
                    .response
                    .leaves()
                    .iter()
                    .position(|l| l.prim.rpl_type() == t)
                {
                    Some(i)
                        if s.response
                            .leaves()
                            .iter()
                            .filter(|l| l.prim.rpl_type() == t)
                            .count()
                            == 1 =>
                    {
                        Some(i)
                    }
                    _ => {
                        return Err(c.err(
                            at,
                            &k.key("result"),
                            format!(
                                "is missing: which field of `{}` is the {t} result?",
                                s.response.name
                            ),
                        ))
                    }
                },
            };
            (args, result)
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    let control = k.str(c, "control")?.map(|x| x.2);
    Ok(CallBinding {
        ext,
        service,
        srv,
        cdr,
        args,
        result,
        timeout_ms,
        control,
    })
}

impl Default for Session {
    fn default() -> Self {
        Session {
            mode: Mode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            scouting: false,
            protocol: Protocol::Ros2,
            domain: 0,
            namespace: String::new(),
            node: "rpl".into(),
        }
    }
}

fn parse_session(c: &Ctx, key: &str, at: usize, t: &Table) -> Result<Session, BindError> {
    let mut k = Keys::new(key, at, t);
    k.known(
        c,
        &[
            "mode",
            "connect",
            "listen",
            "scouting",
            "protocol",
            "domain",
            "namespace",
            "node",
        ],
    )?;
    let mut s = Session::default();
    if let Some((key, at, m)) = k.str(c, "mode")? {
        s.mode = match m.as_str() {
            "peer" => Mode::Peer,
            "client" => Mode::Client,
            _ => return Err(c.err(at, &key, format!("unknown mode `{m}` (peer or client)"))),
        };
    }
    for name in ["connect", "listen"] {
        let Some((key, at, v)) = k.strs(c, name)? else {
            continue;
        };
        if let Some(e) = v
            .iter()
            .find(|e| e.parse::<zenoh::config::EndPoint>().is_err())
        {
            return Err(c.err(
                at,
                &key,
                format!("`{e}` is not a zenoh endpoint (e.g. tcp/127.0.0.1:7447)"),
            ));
        }
        match name {
            "connect" => s.connect = v,
            _ => s.listen = v,
        }
    }
    if let Some(b) = k.bool(c, "scouting")? {
        s.scouting = b;
    }
    if let Some((key, at, m)) = k.str(c, "protocol")? {
        s.protocol = match m.as_str() {
            "ros2" => Protocol::Ros2,
            "zenoh" => Protocol::Zenoh,
            _ => return Err(c.err(at, &key, format!("unknown protocol `{m}` (ros2 or zenoh)"))),
        };
    }
    if let Some((at, d)) = k.int(c, "domain")? {
        s.domain = u32::try_from(d)
            .ok()
            .filter(|&d| d <= 232)
            .ok_or_else(|| c.err(at, &k.key("domain"), "must be a ROS domain id, 0 to 232"))?;
    }
    if let Some((key, at, n)) = k.str(c, "namespace")? {
        let well_formed = n.starts_with('/') && !n.ends_with('/') && !n.contains("//");
        if !n.is_empty() && !well_formed {
            return Err(c.err(at, &key, "must be empty or start with `/` (e.g. /robot1)"));
        }
        s.namespace = n;
    }
    if let Some((key, at, n)) = k.str(c, "node")? {
        if n.is_empty() || !n.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
            return Err(c.err(at, &key, "must be a ROS node name (letters, digits, _)"));
        }
        s.node = n;
    }
    k.done(c)?;
    Ok(s)
}

impl Prim {
    /// The zero of a leaf, for leaves a binding does not fill.
    pub fn zero(self) -> Value {
        Value::zero(self.rpl_type())
    }
}
