//! The binding file: how a program's sensors, events and externs map onto
//! the robot's topics and services, and how to reach it. Everything is
//! checked against the program before anything connects; every error names
//! the file, the key and its line. The format is `docs/ros2.md`'s
//! "Binding file" section.

use crate::codec::Codec;
use crate::iface::{ActionType, MsgType, SrvType, Store};
use crate::plan::{only_leaf, Plan};
use crate::qos::Qos;
use rpl_bytecode::ids::{EventId, ExternId, SensorId};
use rpl_bytecode::module::FAULT_EVENT;
use rpl_bytecode::{Module, Type, TypeDef, Value};
use rpl_harness::toml_file::TomlText;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// A problem in a binding file: the file, line and key, as for scenarios
/// (one type for every TOML file RPL reads).
pub type BindError = rpl_harness::toml_file::FileError;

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
    /// `interfaces`: folders searched for `.msg`, `.srv` and `.action`
    /// files before `AMENT_PREFIX_PATH`, relative to the binding file.
    pub interfaces: Vec<PathBuf>,
    /// `rosout`: the program's `log` lines are published on `/rosout` as
    /// `rcl_interfaces/msg/Log` (ROS 2 only; default off).
    pub rosout: bool,
    /// `use_sim_time`: ticks follow `/clock` (`rosgraph_msgs/msg/Clock`),
    /// as a ROS node's do with `use_sim_time:=true` (ROS 2 only).
    pub use_sim_time: bool,
    /// `protocol = "ros2-dds"`: ROS 2's conventions over DDS instead of
    /// rmw_zenoh (the `ros2` protocol, the same bindings).
    pub dds: bool,
}

/// A sensor fed from a topic.
#[derive(Clone, Debug)]
pub struct SensorBinding {
    /// The sensor, by index.
    pub sensor: SensorId,
    /// The topic (ROS 2) or key expression (zenoh).
    pub topic: String,
    /// The payload, whose plan reads the sensor's one value.
    pub codec: Codec,
    /// `qos`: the subscription's reliability, durability and history.
    pub qos: Qos,
    /// The value before the first message (`initial`), if any.
    pub initial: Option<Value>,
}

/// An event raised by each message on a topic.
#[derive(Clone, Debug)]
pub struct EventBinding {
    /// The event, by index.
    pub event: EventId,
    /// The topic.
    pub topic: String,
    /// The payload, whose plan reads the event's values in order.
    pub codec: Codec,
    /// `qos`: the subscription's reliability, durability and history.
    pub qos: Qos,
}

/// A sync extern that publishes a message per call.
#[derive(Clone, Debug)]
pub struct PublishBinding {
    /// The extern, by index.
    pub ext: ExternId,
    /// The topic.
    pub topic: String,
    /// The payload, whose plan writes the parameters in order (the parts
    /// of the message it does not name are their defaults).
    pub codec: Codec,
    /// `qos`: the publisher's reliability, durability and history.
    pub qos: Qos,
}

/// An async extern served by request/reply.
#[derive(Clone, Debug)]
pub struct CallBinding {
    /// The extern, by index.
    pub ext: ExternId,
    /// The service (ROS 2) or key expression of the queryable (zenoh).
    pub service: String,
    /// The service type (`None`: raw JSON both ways).
    pub srv: Option<Arc<SrvType>>,
    /// The request: the parameters, in order.
    pub request: Codec,
    /// The reply: the call's result, or nothing for unit.
    pub response: Codec,
    /// A reply not in by then fails the call.
    pub timeout_ms: u64,
    /// How long a call waits for the service to appear (`wait_for_service`)
    /// before it fails as not available; 0 fails at once.
    pub wait_ms: u64,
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
    /// `[services.NAME]`: services the program serves.
    pub serves: Vec<ServeBinding>,
    /// `[externs.NAME]` of async externs bound to ROS 2 actions.
    pub actions: Vec<ActionBinding>,
    /// `[actions.NAME]`: actions the program serves.
    pub action_servers: Vec<ActionServerBinding>,
}

/// An action the program serves: each accepted goal is an occurrence of
/// `@NAME(id, …)`; the program sends feedback through the `feedback`
/// extern and ends the goal through the `result` extern, each called with
/// the goal's id.
#[derive(Clone, Debug)]
pub struct ActionServerBinding {
    /// The event each accepted goal raises; its first value is the id.
    pub event: EventId,
    /// The action's name.
    pub action: String,
    /// The action type.
    pub ty: Arc<ActionType>,
    /// `…_SendGoal` request: the event's values after the id, from
    /// `goal.…` (the goal id is read by the bridge).
    pub goal: Codec,
    /// The sync extern `(id: int, …)` that publishes feedback, and the
    /// `…_FeedbackMessage` its parameters after the id fill.
    pub feedback: Option<(ExternId, Codec)>,
    /// The sync extern `(id: int, succeeded: bool, …)` that ends the goal,
    /// and the `…_GetResult` response: `status`, then its parameters after
    /// `succeeded` into `result.…`.
    pub result: (ExternId, Codec),
    /// The event `@C(id: int)` a client's cancel request raises, if bound.
    pub cancel: Option<EventId>,
}

/// An async extern bound to a ROS 2 action (rcl_action over rmw_zenoh):
/// the call sends a goal, its feedback raises an event, its result
/// completes the call, and a quit cancels the goal.
#[derive(Clone, Debug)]
pub struct ActionBinding {
    /// The extern, by index.
    pub ext: ExternId,
    /// The action's name (`/navigate_to_pose`).
    pub action: String,
    /// The action type.
    pub ty: Arc<ActionType>,
    /// `…_SendGoal` request: the parameters into `goal.…` (the goal id is
    /// written by the bridge).
    pub send_goal: Codec,
    /// `…_GetResult` response: `status`, then the call's result from
    /// `result.…` if `result` names one.
    pub get_result: Codec,
    /// `…_FeedbackMessage`: the feedback event, by index, and its values
    /// from `feedback.…`.
    pub feedback: Option<(EventId, Codec)>,
    /// A result not in by then (after the goal was accepted) fails the call.
    pub timeout_ms: u64,
    /// How long a call waits for the action server to appear.
    pub wait_ms: u64,
    /// The extern's return type.
    pub ret: Type,
}

/// The default time an action may take before its call fails.
pub const DEFAULT_ACTION_TIMEOUT_MS: u64 = 3_600_000;

/// A service the program serves: each request is an occurrence of
/// `@NAME(id, …)`, and the program answers by calling the `reply` extern
/// with the same id and the response's values.
#[derive(Clone, Debug)]
pub struct ServeBinding {
    /// The event each request raises, by index; its first value is the
    /// request's id.
    pub event: EventId,
    /// The service (ROS 2) or key expression of the queryable (zenoh).
    pub service: String,
    /// The service type (`None`: raw JSON both ways).
    pub srv: Option<Arc<SrvType>>,
    /// The request: the event's values after the id.
    pub request: Codec,
    /// The sync extern that answers, by index: `(id: int, …)`.
    pub reply: ExternId,
    /// The response: the reply extern's parameters after the id.
    pub response: Codec,
    /// A request not answered by then gets an error reply.
    pub timeout_ms: u64,
}

/// The default reply timeout of an async call.
pub const DEFAULT_TIMEOUT_MS: u64 = 30_000;

type Table<'i> = DeTable<'i>;

struct Ctx<'a> {
    src: TomlText<'a>,
    store: &'a mut Store,
}

impl Ctx<'_> {
    fn err(&self, at: usize, key: &str, message: impl Into<String>) -> BindError {
        self.src.err(at, key, message)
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

/// What a binding's type says a payload is, before the plan is made.
enum Wire {
    Cdr(Arc<MsgType>),
    Json(Arc<MsgType>),
    Raw,
}

impl Wire {
    fn codec(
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

fn message_type(c: &mut Ctx, key: &str, at: usize, name: &str) -> Result<Arc<MsgType>, BindError> {
    c.store
        .message(name)
        .map_err(|e| c.err(at, key, format!("message type `{name}`: {e}")))
}

fn wire_for(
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
fn plan_of(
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
fn paths_for(
    c: &Ctx,
    k: &mut Keys,
    m: &MsgType,
    want: &[Type],
) -> Result<(Vec<String>, String, usize), BindError> {
    paths_at(c, k, "args", m, want)
}

/// The field paths that `key` lists, one per value of `want`; without the
/// key, the whole message for one record, or its only leaf for one scalar.
fn paths_at(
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
fn args_codec(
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
    /// The `[session]` of `file` and nothing bound yet.
    pub fn bare(file: String, session: Session) -> Binding {
        Binding {
            file,
            session,
            sensors: Vec::new(),
            events: Vec::new(),
            publishes: Vec::new(),
            calls: Vec::new(),
            serves: Vec::new(),
            actions: Vec::new(),
            action_servers: Vec::new(),
        }
    }

    /// Parses `text` (the file `file`) and checks it against `module`.
    ///
    /// # Errors
    /// The first problem, with its line and key.
    pub fn parse(text: &str, file: &str, module: &Module) -> Result<Binding, BindError> {
        Binding::parse_with(text, file, module, &mut Store::with_ament(Vec::new()))
    }

    /// As [`Binding::parse`], with interfaces from `store`; the binding's
    /// own `interfaces` folders are searched before the store's.
    ///
    /// # Errors
    /// The first problem, with its line and key.
    pub fn parse_with(
        text: &str,
        file: &str,
        module: &Module,
        store: &mut Store,
    ) -> Result<Binding, BindError> {
        let mut c = Ctx {
            src: TomlText::new(file, text),
            store,
        };
        let root = DeTable::parse(text).map_err(|e| c.src.not_toml(&e))?;
        let mut top = Keys::new("", 0, root.get_ref());
        top.known(
            &c,
            &[
                "session", "sensors", "events", "externs", "services", "actions",
            ],
        )?;
        let session = match top.take("session") {
            None => Session::default(),
            Some((key, v)) => parse_session(&c, &key, v.span().start, table(&c, &key, v)?)?,
        };
        let base = Path::new(file).parent().unwrap_or(Path::new(""));
        let own: Vec<PathBuf> = session.interfaces.iter().map(|f| base.join(f)).collect();
        c.store.prepend(own);
        let mut b = Binding::bare(file.to_owned(), session);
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
                k.known(
                    &c,
                    &["topic", "type", "field", "encoding", "initial", "qos"],
                )?;
                let qos = qos_of(&c, &mut k)?;
                let (_, _, topic) = k.need_str(&c, "topic")?;
                let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                let wire = wire_for(&mut c, p, enc, typ, (&path, at))?;
                let target = match &wire {
                    Wire::Raw => {
                        if let Some((key, _)) = k.take("field") {
                            return Err(c.err(at, &key, "needs a message `type`"));
                        }
                        None
                    }
                    Wire::Cdr(m) | Wire::Json(m) => Some(match k.str(&c, "field")? {
                        Some((key, at, f)) => (f, key, at),
                        None => {
                            let (key, tat) = k.type_at.clone().unwrap_or((k.key("field"), at));
                            if ty.def().is_some() {
                                (String::new(), key, tat)
                            } else {
                                match only_leaf(m) {
                                    Some(leaf) => (leaf, key, tat),
                                    None => {
                                        return Err(c.err(
                                            at,
                                            &k.key("field"),
                                            format!(
                                                "is missing: `{}` has several fields ({})",
                                                m.name,
                                                m.field_names()
                                            ),
                                        ))
                                    }
                                }
                            }
                        }
                    }),
                };
                let codec = wire.codec(
                    |m| {
                        let (f, key, at) = target.expect("a message wire has a target");
                        plan_of(&c, &key, at, m, &[(&f, ty)], &module.types)
                    },
                    &[ty],
                )?;
                let initial = match k.take("initial") {
                    None => None,
                    Some((key, v)) => Some(value_of(&c, &key, v, ty)?),
                };
                k.done(&c)?;
                b.sensors.push(SensorBinding {
                    sensor: SensorId(s as u32),
                    topic,
                    codec,
                    qos,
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
                    .filter(|&e| e != EventId(FAULT_EVENT))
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
                let want: Vec<Type> = module.events[e.ix()].outputs.iter().map(|o| o.1).collect();
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                k.known(&c, &["topic", "type", "args", "encoding", "qos"])?;
                let qos = qos_of(&c, &mut k)?;
                let (_, _, topic) = k.need_str(&c, "topic")?;
                let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                let wire = wire_for(&mut c, p, enc, typ, (&path, at))?;
                let codec = args_codec(&mut c, &mut k, &wire, &want, &module.types)?;
                k.done(&c)?;
                b.events.push(EventBinding {
                    event: e,
                    topic,
                    codec,
                    qos,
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
                const CALL_KEYS: [&str; 8] = [
                    "service",
                    "type",
                    "args",
                    "result",
                    "timeout_ms",
                    "wait_ms",
                    "control",
                    "encoding",
                ];
                const ACTION_KEYS: [&str; 8] = [
                    "action",
                    "type",
                    "args",
                    "result",
                    "feedback",
                    "feedback_args",
                    "timeout_ms",
                    "wait_ms",
                ];
                const PUBLISH_KEYS: [&str; 5] = ["topic", "type", "args", "encoding", "qos"];
                let is_action =
                    def.is_async && k.entries.iter().any(|(n, _)| n.get_ref() == "action");
                k.known(
                    &c,
                    if is_action {
                        &ACTION_KEYS
                    } else if def.is_async {
                        &CALL_KEYS
                    } else {
                        &PUBLISH_KEYS
                    },
                )?;
                if is_action {
                    if p != Protocol::Ros2 {
                        return Err(c.err(at, &k.key("action"), "needs protocol = \"ros2\""));
                    }
                    let a = parse_action(&mut c, &mut k, ExternId(x as u32), module)?;
                    k.done(&c)?;
                    b.actions.push(a);
                } else if def.is_async {
                    b.calls.push(parse_call(
                        &mut c,
                        &mut k,
                        p,
                        ExternId(x as u32),
                        &def.params,
                        def.ret,
                        &module.types,
                    )?);
                    k.done(&c)?;
                } else {
                    if def.ret != Type::Unit {
                        return Err(c.err(at, &path, format!("`{}` returns {}; a sync extern bound to a topic publishes and returns nothing", def.name, def.ret)));
                    }
                    let qos = qos_of(&c, &mut k)?;
                    let (_, _, topic) = k.need_str(&c, "topic")?;
                    let (enc, typ) = (k.str(&c, "encoding")?, k.str(&c, "type")?);
                    let wire = wire_for(&mut c, p, enc, typ, (&path, at))?;
                    let codec = args_codec(&mut c, &mut k, &wire, &def.params, &module.types)?;
                    k.done(&c)?;
                    b.publishes.push(PublishBinding {
                        ext: ExternId(x as u32),
                        topic,
                        codec,
                        qos,
                    });
                }
            }
        }
        if let Some((key, v)) = top.take("services") {
            for (name, entry) in table(&c, &key, v)? {
                let path = format!("{key}.{}", name.get_ref());
                let at = name.span().start;
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                k.known(
                    &c,
                    &[
                        "service",
                        "type",
                        "args",
                        "reply",
                        "result",
                        "timeout_ms",
                        "encoding",
                    ],
                )?;
                let serve = parse_serve(&mut c, &mut k, p, name.get_ref(), module)?;
                let reply_key = k.key("reply");
                k.done(&c)?;
                let ext = serve.reply;
                if b.publishes.iter().any(|x| x.ext == ext)
                    || b.calls.iter().any(|x| x.ext == ext)
                    || b.actions.iter().any(|x| x.ext == ext)
                    || b.serves.iter().any(|x| x.reply == ext)
                {
                    return Err(c.err(
                        at,
                        &reply_key,
                        format!(
                            "`{}` is bound already: a reply extern answers one service and is bound nowhere else",
                            module.externs[ext.ix()].name
                        ),
                    ));
                }
                b.serves.push(serve);
            }
        }
        if let Some((key, v)) = top.take("actions") {
            for (name, entry) in table(&c, &key, v)? {
                let path = format!("{key}.{}", name.get_ref());
                let at = name.span().start;
                if p != Protocol::Ros2 {
                    return Err(c.err(at, &path, "needs protocol = \"ros2\""));
                }
                let mut k = Keys::new(&path, at, table(&c, &path, entry)?);
                k.known(
                    &c,
                    &[
                        "action",
                        "type",
                        "args",
                        "feedback",
                        "feedback_args",
                        "result",
                        "result_args",
                        "cancel",
                    ],
                )?;
                let a = parse_action_server(&mut c, &mut k, name.get_ref(), module)?;
                for ext in std::iter::once(a.result.0).chain(a.feedback.as_ref().map(|f| f.0)) {
                    let used = b.publishes.iter().any(|x| x.ext == ext)
                        || b.calls.iter().any(|x| x.ext == ext)
                        || b.actions.iter().any(|x| x.ext == ext)
                        || b.serves.iter().any(|x| x.reply == ext)
                        || b.action_servers.iter().any(|x| {
                            x.result.0 == ext || x.feedback.as_ref().is_some_and(|f| f.0 == ext)
                        });
                    if used {
                        return Err(c.err(
                            at,
                            &path,
                            format!(
                                "`{}` is bound already: an action server's externs are bound nowhere else",
                                module.externs[ext.ix()].name
                            ),
                        ));
                    }
                }
                k.done(&c)?;
                b.action_servers.push(a);
            }
        }
        top.done(&c)?;
        for (x, def) in module.externs.iter().enumerate() {
            let x = ExternId(x as u32);
            let bound = b.publishes.iter().any(|p| p.ext == x)
                || b.calls.iter().any(|p| p.ext == x)
                || b.serves.iter().any(|p| p.reply == x)
                || b.actions.iter().any(|p| p.ext == x)
                || b.action_servers
                    .iter()
                    .any(|a| a.result.0 == x || a.feedback.as_ref().is_some_and(|f| f.0 == x));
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

/// `qos`: a profile's name (`"sensor_data"`), or a table of
/// `reliability` (`"reliable"`, `"best_effort"`), `durability`
/// (`"volatile"`, `"transient_local"`), `depth` (keep last N, 1 to 10000)
/// and `history` (`"keep_last"`, `"keep_all"`), each defaulting to ROS 2's
/// default profile.
fn qos_of(c: &Ctx, k: &mut Keys) -> Result<Qos, BindError> {
    let Some((key, v)) = k.take("qos") else {
        return Ok(Qos::DEFAULT);
    };
    let at = v.span().start;
    if let DeValue::String(name) = v.get_ref() {
        return Qos::preset(name).ok_or_else(|| {
            c.err(
                at,
                &key,
                format!("unknown QoS profile `{name}` (default, sensor_data, latched, or a table)"),
            )
        });
    }
    let mut q = Keys::new(&key, at, table(c, &key, v)?);
    q.known(c, &["reliability", "durability", "depth", "history"])?;
    let mut qos = Qos::DEFAULT;
    if let Some((key, at, r)) = q.str(c, "reliability")? {
        qos.reliable = match r.as_str() {
            "reliable" => true,
            "best_effort" => false,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown reliability `{r}` (reliable or best_effort)"),
                ))
            }
        };
    }
    if let Some((key, at, d)) = q.str(c, "durability")? {
        qos.transient_local = match d.as_str() {
            "volatile" => false,
            "transient_local" => true,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown durability `{d}` (volatile or transient_local)"),
                ))
            }
        };
    }
    if let Some((at, n)) = q.int(c, "depth")? {
        qos.depth = Some(
            u32::try_from(n)
                .ok()
                .filter(|n| (1..=10_000).contains(n))
                .ok_or_else(|| c.err(at, &q.key("depth"), "must be 1 to 10000"))?,
        );
    }
    if let Some((key, at, h)) = q.str(c, "history")? {
        match h.as_str() {
            "keep_last" => {}
            "keep_all" => qos.depth = None,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown history `{h}` (keep_last or keep_all)"),
                ))
            }
        }
    }
    q.done(c)?;
    Ok(qos)
}

/// `[externs.NAME]` with `action = "/name"`: the goal from the extern's
/// parameters (`args`, paths in the action's Goal), the call's result
/// (`result`, a path in its Result; without it a `bool` extern returns
/// whether the goal succeeded, a unit one nothing), and the feedback event
/// (`feedback = "Event"`, its values from `feedback_args`, paths in the
/// Feedback).
fn parse_action(
    c: &mut Ctx,
    k: &mut Keys,
    ext: ExternId,
    module: &Module,
) -> Result<ActionBinding, BindError> {
    let at = k.at;
    let def = &module.externs[ext.ix()];
    let (_, _, action) = k.need_str(c, "action")?;
    let (tkey, tat, tname) = k.str(c, "type")?.ok_or_else(|| {
        c.err(
            at,
            &k.key("type"),
            "is missing (an action has an action type)",
        )
    })?;
    let ty = c
        .store
        .action(&tname)
        .map_err(|e| c.err(tat, &tkey, format!("action type `{tname}`: {e}")))?;
    let types = &module.types;
    let cdr = |p: Plan| Codec::Cdr(Arc::new(p));
    // The goal: paths in the Goal, under `goal.` in the SendGoal request.
    let (paths, key, kat) = paths_at(c, k, "args", &ty.goal, &def.params)?;
    let under = |prefix: &str, p: &str| {
        if p.is_empty() {
            prefix.to_owned()
        } else {
            format!("{prefix}.{p}")
        }
    };
    let goal_paths: Vec<String> = paths.iter().map(|p| under("goal", p)).collect();
    let targets: Vec<(&str, Type)> = goal_paths
        .iter()
        .map(String::as_str)
        .zip(def.params.iter().copied())
        .collect();
    let send_goal = cdr(plan_of(
        c,
        &key,
        kat,
        &ty.send_goal.request,
        &targets,
        types,
    )?);
    // The result: `status`, then the named Result field.
    let result_path = match (k.str(c, "result")?, def.ret) {
        (Some((key, at, f)), Type::Unit) => {
            return Err(c.err(at, &key, format!("the extern returns nothing; `{f}` has nowhere to go")))
        }
        (Some((key, at, f)), t) => Some((under("result", &f), key, at, t)),
        (None, Type::Unit | Type::Bool) => None,
        (None, t) => {
            return Err(c.err(
                at,
                &k.key("result"),
                format!(
                    "is missing: which field of `{}` is the {} result? (its fields: {}; a bool extern without `result` returns whether the goal succeeded)",
                    ty.result.name,
                    rpl_bytecode::type_name(types, t),
                    ty.result.field_names()
                ),
            ))
        }
    };
    let get_result = match &result_path {
        None => plan_of(
            c,
            "",
            at,
            &ty.get_result.response,
            &[("status", Type::Int)],
            types,
        )?,
        Some((p, key, at, t)) => plan_of(
            c,
            key,
            *at,
            &ty.get_result.response,
            &[("status", Type::Int), (p, *t)],
            types,
        )?,
    };
    let feedback = match k.str(c, "feedback")? {
        None => {
            if let Some((key, _)) = k.take("feedback_args") {
                return Err(c.err(at, &key, "needs `feedback`, the event the feedback raises"));
            }
            None
        }
        Some((key, fat, name)) => {
            let e = module
                .event(&name)
                .filter(|&e| e != EventId(FAULT_EVENT))
                .ok_or_else(|| {
                    c.err(
                        fat,
                        &key,
                        format!("the program has no event `{name}` feedback can raise"),
                    )
                })?;
            let want: Vec<Type> = module.events[e.ix()].outputs.iter().map(|o| o.1).collect();
            let (paths, key, kat) = paths_at(c, k, "feedback_args", &ty.feedback, &want)?;
            let fb_paths: Vec<String> = paths.iter().map(|p| under("feedback", p)).collect();
            let targets: Vec<(&str, Type)> = fb_paths
                .iter()
                .map(String::as_str)
                .zip(want.iter().copied())
                .collect();
            Some((
                e,
                cdr(plan_of(
                    c,
                    &key,
                    kat,
                    &ty.feedback_message,
                    &targets,
                    types,
                )?),
            ))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_ACTION_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    let wait_ms = match k.int(c, "wait_ms")? {
        None => 0,
        Some((_, n)) if n >= 0 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("wait_ms"), "must be 0 or more")),
    };
    Ok(ActionBinding {
        ext,
        action,
        ty,
        send_goal,
        get_result: cdr(get_result),
        feedback,
        timeout_ms,
        wait_ms,
        ret: def.ret,
    })
}

/// A sync extern `(id: int, …)` named by `key`, returning nothing: its
/// index and the parameters after the id.
fn id_extern<'m>(
    c: &Ctx,
    k: &mut Keys,
    key: &str,
    module: &'m Module,
    shape: &str,
) -> Result<Option<(ExternId, &'m [Type])>, BindError> {
    let Some((rkey, rat, name)) = k.str(c, key)? else {
        return Ok(None);
    };
    let x = module
        .externs
        .iter()
        .position(|x| x.name == name)
        .ok_or_else(|| c.err(rat, &rkey, format!("the program has no extern `{name}`")))?;
    let def = &module.externs[x];
    match def.params.split_first() {
        Some((&Type::Int, rest)) if !def.is_async && def.ret == Type::Unit => {
            Ok(Some((ExternId(x as u32), rest)))
        }
        _ => Err(c.err(
            rat,
            &rkey,
            format!("`{name}` must be sync, return nothing and take the goal's id first: `extern fn {name}(id: int, {shape})`"),
        )),
    }
}

/// The event `@NAME(id: int, …)` that a served goal or request (`what`)
/// raises, and its value types (the id's first).
fn id_event(
    c: &Ctx,
    k: &Keys,
    name: &str,
    module: &Module,
    what: &str,
) -> Result<(EventId, Vec<Type>), BindError> {
    let event = module
        .event(name)
        .filter(|&e| e != EventId(FAULT_EVENT))
        .ok_or_else(|| {
            c.err(
                k.at,
                &k.path,
                format!("the program has no event `{name}` a {what} can raise"),
            )
        })?;
    let outs: Vec<Type> = module.events[event.ix()]
        .outputs
        .iter()
        .map(|o| o.1)
        .collect();
    if outs.first() != Some(&Type::Int) {
        return Err(c.err(
            k.at,
            &k.path,
            format!("the event's first value is the {what}'s id: declare `@{name}(id: int, …)`"),
        ));
    }
    Ok((event, outs))
}

/// `[actions.NAME]`: each accepted goal raises `@NAME(id: int, …)` with
/// the Goal's fields (`args`); `feedback = "f"`, `extern fn f(id: int,
/// …)`, publishes feedback (`feedback_args`); `result = "r"`, `extern fn
/// r(id: int, succeeded: bool, …)`, ends the goal (`result_args`); a
/// client's cancel raises `cancel = "C"`, `@C(id: int)`.
fn parse_action_server(
    c: &mut Ctx,
    k: &mut Keys,
    name: &str,
    module: &Module,
) -> Result<ActionServerBinding, BindError> {
    let at = k.at;
    let (event, outs) = id_event(c, k, name, module, "goal")?;
    let want = &outs[1..];
    let (_, _, action) = k.need_str(c, "action")?;
    let (tkey, tat, tname) = k.need_str(c, "type")?;
    let ty = c
        .store
        .action(&tname)
        .map_err(|e| c.err(tat, &tkey, format!("action type `{tname}`: {e}")))?;
    let types = &module.types;
    let cdr = |p: Plan| Codec::Cdr(Arc::new(p));
    let under = |prefix: &str, p: &str| {
        if p.is_empty() {
            prefix.to_owned()
        } else {
            format!("{prefix}.{p}")
        }
    };
    let plan_under = |c: &mut Ctx,
                      k: &mut Keys,
                      key: &str,
                      inner: &Arc<MsgType>,
                      outer: &Arc<MsgType>,
                      prefix: &str,
                      lead: &[(&str, Type)],
                      want: &[Type]|
     -> Result<Codec, BindError> {
        let (paths, pkey, kat) = paths_at(c, k, key, inner, want)?;
        let full: Vec<String> = paths.iter().map(|p| under(prefix, p)).collect();
        let mut targets: Vec<(&str, Type)> = lead.to_vec();
        targets.extend(full.iter().map(String::as_str).zip(want.iter().copied()));
        Ok(cdr(plan_of(c, &pkey, kat, outer, &targets, types)?))
    };
    let goal = plan_under(
        c,
        k,
        "args",
        &ty.goal,
        &ty.send_goal.request,
        "goal",
        &[],
        want,
    )?;
    let feedback = match id_extern(c, k, "feedback", module, "…")? {
        None => None,
        Some((x, rest)) => Some((
            x,
            plan_under(
                c,
                k,
                "feedback_args",
                &ty.feedback,
                &ty.feedback_message,
                "feedback",
                &[],
                rest,
            )?,
        )),
    };
    let (rx, rest) = id_extern(c, k, "result", module, "succeeded: bool, …")?.ok_or_else(|| {
        c.err(
            at,
            &k.key("result"),
            "is missing: the extern that ends a goal",
        )
    })?;
    let Some((&Type::Bool, rest)) = rest.split_first() else {
        return Err(c.err(
            at,
            &k.key("result"),
            format!("`{}` takes the goal's id, then whether it succeeded: `(id: int, succeeded: bool, …)`", module.externs[rx.ix()].name),
        ));
    };
    let result = (
        rx,
        plan_under(
            c,
            k,
            "result_args",
            &ty.result,
            &ty.get_result.response,
            "result",
            &[("status", Type::Int)],
            rest,
        )?,
    );
    let cancel = match k.str(c, "cancel")? {
        None => None,
        Some((key, cat, n)) => {
            let e = module
                .event(&n)
                .filter(|&e| e != EventId(FAULT_EVENT))
                .ok_or_else(|| {
                    c.err(
                        cat,
                        &key,
                        format!("the program has no event `{n}` a cancel can raise"),
                    )
                })?;
            let o: Vec<Type> = module.events[e.ix()].outputs.iter().map(|o| o.1).collect();
            if o != [Type::Int] {
                return Err(c.err(
                    cat,
                    &key,
                    format!("a cancel event carries the goal's id: declare `@{n}(id: int)`"),
                ));
            }
            Some(e)
        }
    };
    Ok(ActionServerBinding {
        event,
        action,
        ty,
        goal,
        feedback,
        result,
        cancel,
    })
}

/// `[services.NAME]`: the event `@NAME(id: int, …)` that each request
/// raises, and the sync extern `reply = "f"`, `extern fn f(id: int, …)`,
/// whose call answers it.
fn parse_serve(
    c: &mut Ctx,
    k: &mut Keys,
    p: Protocol,
    name: &str,
    module: &Module,
) -> Result<ServeBinding, BindError> {
    let at = k.at;
    let (event, outs) = id_event(c, k, name, module, "request")?;
    let want = &outs[1..];
    let (_, _, service) = k.need_str(c, "service")?;
    let (rkey, rat, reply_name) = k.need_str(c, "reply")?;
    let reply = module
        .externs
        .iter()
        .position(|x| x.name == reply_name)
        .ok_or_else(|| {
            c.err(
                rat,
                &rkey,
                format!("the program has no extern `{reply_name}`"),
            )
        })?;
    let def = &module.externs[reply];
    let Some((&Type::Int, resp_want)) = def
        .params
        .split_first()
        .filter(|_| !def.is_async && def.ret == Type::Unit)
    else {
        return Err(c.err(
            rat,
            &rkey,
            format!("a reply extern is sync, returns nothing and takes the request's id first: `extern fn {reply_name}(id: int, …)`"),
        ));
    };
    let enc = k.str(c, "encoding")?;
    let srv = match k.str(c, "type")? {
        None => None,
        Some((key, at, n)) => Some(
            c.store
                .service(&n)
                .map_err(|e| c.err(at, &key, format!("service type `{n}`: {e}")))?,
        ),
    };
    let cdr = match (p, enc.as_ref().map(|e| e.2.as_str()), &srv) {
        (Protocol::Ros2, None | Some("cdr"), Some(_)) | (Protocol::Zenoh, Some("cdr"), Some(_)) => {
            true
        }
        (Protocol::Ros2, _, None) => {
            return Err(c.err(
                at,
                &k.key("type"),
                "is missing (a ROS 2 service has a service type)",
            ))
        }
        (Protocol::Zenoh, None | Some("json"), _) => false,
        (_, Some(e), _) => {
            let (key, at) = enc.as_ref().map(|x| (x.0.clone(), x.1)).unwrap_or_default();
            return Err(c.err(at, &key, format!("encoding `{e}` is not possible here (ROS 2: cdr; zenoh: json, or cdr with a `type`)")));
        }
    };
    let (request, response) = match &srv {
        None => (Codec::Raw(want.to_vec()), Codec::Raw(resp_want.to_vec())),
        Some(t) => {
            let wrap = |pl: Plan| {
                if cdr {
                    Codec::Cdr(Arc::new(pl))
                } else {
                    Codec::Json(Arc::new(pl))
                }
            };
            let (paths, key, kat) = paths_at(c, k, "args", &t.request, want)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(want.iter().copied())
                .collect();
            let req = plan_of(c, &key, kat, &t.request, &targets, &module.types)?;
            let (paths, key, kat) = paths_at(c, k, "result", &t.response, resp_want)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(resp_want.iter().copied())
                .collect();
            let resp = plan_of(c, &key, kat, &t.response, &targets, &module.types)?;
            (wrap(req), wrap(resp))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    Ok(ServeBinding {
        event,
        service,
        srv,
        request,
        reply: ExternId(reply as u32),
        response,
        timeout_ms,
    })
}

fn parse_call(
    c: &mut Ctx,
    k: &mut Keys,
    p: Protocol,
    ext: ExternId,
    params: &[Type],
    ret: Type,
    types: &[TypeDef],
) -> Result<CallBinding, BindError> {
    let at = k.at;
    let (_, _, service) = k.need_str(c, "service")?;
    let enc = k.str(c, "encoding")?;
    let srv = match k.str(c, "type")? {
        None => None,
        Some((key, at, name)) => Some(
            c.store
                .service(&name)
                .map_err(|e| c.err(at, &key, format!("service type `{name}`: {e}")))?,
        ),
    };
    let cdr = match (p, enc.as_ref().map(|e| e.2.as_str()), &srv) {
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
    let (request, response) = match &srv {
        None => {
            if let Some((key, _)) = k.take("result") {
                return Err(c.err(at, &key, "needs a service `type`"));
            }
            let rets: Vec<Type> = if ret == Type::Unit {
                Vec::new()
            } else {
                vec![ret]
            };
            (Codec::Raw(params.to_vec()), Codec::Raw(rets))
        }
        Some(s) => {
            let (paths, key, kat) = paths_for(c, k, &s.request, params)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(params.iter().copied())
                .collect();
            let req = plan_of(c, &key, kat, &s.request, &targets, types)?;
            let result = match (k.str(c, "result")?, ret) {
                (None, Type::Unit) => None,
                (Some((key, at, f)), Type::Unit) => {
                    return Err(c.err(
                        at,
                        &key,
                        format!("the extern returns nothing; `{f}` has nowhere to go"),
                    ))
                }
                (Some((key, at, f)), _) => Some((f, key, at)),
                (None, t) => {
                    // The one top-level field that can carry the result.
                    let fits: Vec<&str> = s
                        .response
                        .fields
                        .iter()
                        .filter(|f| Plan::new(&s.response, &[(&f.name, t)], types).is_ok())
                        .map(|f| f.name.as_str())
                        .collect();
                    match fits.as_slice() {
                        [one] => Some(((*one).to_owned(), k.key("result"), at)),
                        _ => {
                            return Err(c.err(
                                at,
                                &k.key("result"),
                                format!(
                                    "is missing: which field of `{}` is the {} result? (its fields: {})",
                                    s.response.name,
                                    rpl_bytecode::type_name(types, t),
                                    s.response.field_names()
                                ),
                            ))
                        }
                    }
                }
            };
            let resp = match result {
                None => plan_of(c, "", at, &s.response, &[], types)?,
                Some((f, key, at)) => plan_of(c, &key, at, &s.response, &[(&f, ret)], types)?,
            };
            let wrap = |p: Plan| {
                if cdr {
                    Codec::Cdr(Arc::new(p))
                } else {
                    Codec::Json(Arc::new(p))
                }
            };
            (wrap(req), wrap(resp))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    let wait_ms = match k.int(c, "wait_ms")? {
        None => 0,
        Some((_, n)) if n >= 0 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("wait_ms"), "must be 0 or more")),
    };
    let control = k.str(c, "control")?.map(|x| x.2);
    Ok(CallBinding {
        ext,
        service,
        srv,
        request,
        response,
        timeout_ms,
        wait_ms,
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
            interfaces: Vec::new(),
            rosout: false,
            use_sim_time: false,
            dds: false,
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
            "interfaces",
            "rosout",
            "use_sim_time",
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
    if let Some(b) = k.bool(c, "rosout")? {
        s.rosout = b;
    }
    if let Some(b) = k.bool(c, "use_sim_time")? {
        s.use_sim_time = b;
    }
    if let Some((key, at, m)) = k.str(c, "protocol")? {
        s.protocol = match m.as_str() {
            "ros2" => Protocol::Ros2,
            "ros2-dds" => {
                s.dds = true;
                Protocol::Ros2
            }
            "zenoh" => Protocol::Zenoh,
            _ => {
                return Err(c.err(
                    at,
                    &key,
                    format!("unknown protocol `{m}` (ros2, ros2-dds or zenoh)"),
                ))
            }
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
    if let Some((_, _, folders)) = k.strs(c, "interfaces")? {
        s.interfaces = folders.into_iter().map(PathBuf::from).collect();
    }
    if let Some((key, at, n)) = k.str(c, "node")? {
        if n.is_empty() || !n.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
            return Err(c.err(at, &key, "must be a ROS node name (letters, digits, _)"));
        }
        s.node = n;
    }
    for (key, on) in [("rosout", s.rosout), ("use_sim_time", s.use_sim_time)] {
        if on && s.protocol != Protocol::Ros2 {
            return Err(c.err(at, &k.key(key), "needs protocol = \"ros2\""));
        }
    }
    k.done(c)?;
    Ok(s)
}
