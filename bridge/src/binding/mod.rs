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

mod actions;
mod keys;
mod services;
mod session;
mod wire;

use actions::{id_event, parse_action, parse_action_server};
use keys::{table, value_of, Ctx, Keys, Table};
use services::{parse_call, parse_serve};
use session::{parse_session, qos_of};
use wire::{args_codec, paths_at, paths_for, plan_of, wire_for, Wire};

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

/// The event `name` if a message, a request or a goal may raise it:
/// any of the program's but `@Fault`, which only the runtime raises.
fn raisable(module: &Module, name: &str) -> Option<EventId> {
    module.event(name).filter(|&e| e != EventId(FAULT_EVENT))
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
                let e = raisable(module, name.get_ref()).ok_or_else(|| {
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
