//! The live bridge: one zenoh session that turns the robot's messages into
//! a running VM's inputs and its actions into messages.
//!
//! Nothing here blocks a tick. Subscriber callbacks (zenoh's threads)
//! decode and hand each input to the host's queue (`inbound`); a full
//! queue is counted. Sync externs called by the VM encode on the tick
//! thread and hand the payload to a publisher thread through a bounded
//! queue; a full one is counted. Async calls are zenoh queries whose
//! replies come back through `inbound` as completions. Every message the
//! bridge drops is counted ([`BridgeStats`]) and reported with its reason
//! ([`Bridge::take_problems`]).

use crate::binding::{Binding, CallBinding, Mode, Protocol};
use crate::codec::Codec;
use crate::iface::{dds_name, MsgType, Store};
use crate::keys::{self, Entity};
use crate::plan::Plan;
use crate::qos::Qos;
use crate::rihs;
use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use rpl_bytecode::ids::ExternId;
use rpl_bytecode::{Module, Type, Value};
use rpl_vm::{AsyncCall, Input, Linker, Ticket};
use std::collections::BTreeMap;
use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;

mod action;
mod action_server;
#[cfg(feature = "dds")]
mod dds;
#[cfg(not(feature = "dds"))]
mod dds_off;
#[cfg(not(feature = "dds"))]
use dds_off as dds;
mod calls;
mod config;
mod graph;
mod serve;
mod shared;
use action::Actions;
pub use action::GoalNote;
use action_server::Servers;
use calls::{send_query, Call, Job, Query, Retrier};
pub use config::zenoh_config;
use config::{
    advanced_publisher, advanced_subscriber, clock_reading, ros_codec, rosout_codec, rosout_values,
    OnClock, CLOCK_QOS, ROSOUT_QOS,
};
use graph::Graph;
use serve::{Served, Service};
use shared::{attachment, attachment_of, Counters, Endpoint, Shared};
use zenoh::Wait;

/// Publications waiting for the publisher thread, at most.
pub const PUBLISH_QUEUE: usize = 1024;
/// Problems kept for [`Bridge::take_problems`] between two takes; more
/// are counted in [`BridgeStats::problems_unreported`].
pub const MAX_PROBLEMS: usize = 1024;
/// Calls in flight at once, at most: one more fails at once, counted, so
/// that the call map stays bounded whatever the program does.
pub const MAX_IN_FLIGHT: usize = 4096;
/// A call whose query ends with no reply this long before its timeout
/// found no server (zenoh ends a query at once when nothing matches it).
const NO_SERVER_MARGIN: Duration = Duration::from_millis(50);
/// How often a call that waits for its service (`wait_ms`) asks again.
const WAIT_RETRY: Duration = Duration::from_millis(100);
/// How long an action's send_goal and cancel_goal wait for their answer.
const DEFAULT_ACTION_REPLY_MS: u64 = 10_000;

/// Why the bridge did not start.
#[derive(Debug)]
pub struct BridgeError(pub String);

impl fmt::Display for BridgeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BridgeError {}

/// What the bridge has done, by count. Every message it did not deliver is
/// in one of the `*_dropped`, `bad_*` or `*_failed` counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BridgeStats {
    /// Messages received on bound topics.
    pub received: u64,
    /// Of those, payloads that did not decode (dropped).
    pub bad_messages: u64,
    /// Inputs the host's queue refused (dropped).
    pub inputs_dropped: u64,
    /// Messages published for sync externs.
    pub published: u64,
    /// Publications dropped because the publisher queue was full.
    pub publish_dropped: u64,
    /// Publications zenoh refused.
    pub publish_failed: u64,
    /// Async calls sent as queries.
    pub calls: u64,
    /// Calls completed by a reply.
    pub replies: u64,
    /// Calls failed: an error reply, a reply that did not decode, or none
    /// within the timeout.
    pub calls_failed: u64,
    /// Replies to calls already cancelled (dropped).
    pub late_replies: u64,
    /// Cancel, pause and resume notices sent.
    pub notices: u64,
    /// Problems beyond [`MAX_PROBLEMS`] between two takes.
    pub problems_unreported: u64,
    /// `/clock` messages that moved the simulated clock.
    pub clock_messages: u64,
    /// Requests to the services the program serves.
    pub requests: u64,
    /// Of those, answered by the program.
    pub answered: u64,
    /// Of those, answered with an error: not decoded, too many waiting,
    /// not taken by the VM, not answered in time, an answer that did not
    /// encode or send, or the run stopped.
    pub requests_failed: u64,
    /// Answers to requests that were not waiting (dropped).
    pub answers_unknown: u64,
}

/// A message, input or action the bridge dropped or failed, and why; or
/// a warning about a peer (`type`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// What was lost: `message`, `input`, `publish`, `call`, `reply`, …;
    /// or for a warning, what it is about.
    pub what: &'static str,
    /// The topic, service or extern it concerned.
    pub topic: String,
    /// Why.
    pub reason: String,
}

impl Problem {
    /// Whether this warns of something rather than reports a loss: a
    /// peer's endpoint whose type hash differs from ours (over DDS).
    pub fn is_warning(&self) -> bool {
        self.what == "type"
    }
}

/// Takes each input for the VM, or says why not (a full queue, a run that
/// is stopping). It must not block.
pub type Inbound = Box<dyn Fn(Input) -> Result<(), String> + Send + Sync>;

/// What the publisher thread sends.
enum Out {
    /// A sync extern's message, on publisher `.0`.
    Publish(usize, Vec<u8>),
    /// The program's answer to request `.1` through reply extern `.0`.
    Answer(String, i64, Result<Vec<u8>, String>),
    /// Work that sends (an action server's feedback or result).
    Run(Box<dyn FnOnce() + Send>),
}

/// A declared publisher and its endpoint.
struct Pub {
    key: String,
    publisher: zenoh_ext::AdvancedPublisher<'static>,
    endpoint: Endpoint,
}

/// A running bridge. Dropping it (or [`Bridge::close`]) undeclares
/// everything and closes the session.
pub struct Bridge {
    session: zenoh::Session,
    shared: Arc<Shared>,
    ros: bool,
    calls: BTreeMap<ExternId, Arc<Call>>,
    publish_tx: Option<Sender<Out>>,
    publish_rx: Option<Receiver<Out>>,
    /// The services the program serves, and their waiting requests.
    served: Arc<Served>,
    /// The async externs bound to actions, and their goals in flight.
    actions: Arc<Actions>,
    /// The actions the program serves, and their goals.
    action_servers: Arc<Servers>,
    /// The DDS side, for `protocol = "ros2-dds"`.
    dds: Option<Arc<dds::Dds>>,
    queryables: Mutex<Vec<zenoh::query::Queryable<()>>>,
    publishers: Arc<Vec<Pub>>,
    publisher_thread: Option<std::thread::JoinHandle<()>>,
    /// The `control` topics' publishers (one per topic) and their codec.
    notices: Vec<Pub>,
    notice_codec: Codec,
    /// `/rosout`, when the binding asks for it.
    rosout: Option<(Pub, Codec)>,
    retry: Retrier,
    subscribers: Mutex<Vec<zenoh_ext::AdvancedSubscriber<()>>>,
    graph: Graph,
}

impl Bridge {
    /// Opens the session of `binding` (checked against `module`) and
    /// declares its publishers, service clients and liveliness tokens.
    /// Nothing is received until [`Bridge::start`].
    ///
    /// # Errors
    /// zenoh could not open the session or declare a key.
    pub fn open(binding: &Binding, module: &Module) -> Result<Bridge, BridgeError> {
        // Over DDS, the DDS side carries the topics and services; the zenoh
        // side is then empty (a session that declares nothing, on loopback).
        let dds = if binding.session.dds {
            Some(Arc::new(dds::Dds::open(binding)?))
        } else {
            None
        };
        let zenoh_side;
        let binding = match &dds {
            None => binding,
            Some(_) => {
                zenoh_side = Binding::bare(
                    binding.file.clone(),
                    crate::binding::Session {
                        protocol: Protocol::Zenoh,
                        connect: Vec::new(),
                        dds: false,
                        ..binding.session.clone()
                    },
                );
                &zenoh_side
            }
        };
        let s = &binding.session;
        let ros = s.protocol == Protocol::Ros2;
        let zerr =
            |what: &str, e: zenoh::Error| BridgeError(format!("{}: {what}: {e}", binding.file));
        let session = zenoh::open(zenoh_config(binding)?)
            .wait()
            .map_err(|e| zerr("cannot open the zenoh session", e))?;
        let zid = session.zid().to_string();
        let shared = Arc::new(Shared {
            counters: Counters::default(),
            problems: Mutex::new(Vec::new()),
            notes: Mutex::new(Vec::new()),
            inbound: std::sync::OnceLock::new(),
            outstanding: Mutex::new(BTreeMap::new()),
        });
        let mut graph = Graph {
            ros,
            zid,
            next_id: 1,
            tokens: Vec::new(),
        };
        graph.declare(&session, binding, Entity::Node, None)?;
        // A publisher with its token (ROS 2) and its own endpoint.
        let declare_pub = |graph: &mut Graph, topic: &str, m: Option<&Arc<MsgType>>, qos: Qos| {
            let key = keys::topic_key(s, topic, m.map(|m| &**m));
            let gid = match m {
                Some(m) => graph.topic(
                    &session,
                    binding,
                    Entity::Publisher,
                    &keys::qualify(&s.namespace, topic),
                    m,
                    qos,
                )?,
                None => [0; 16],
            };
            let publisher = advanced_publisher(&session, key.clone(), qos)
                .wait()
                .map_err(|e| zerr(&format!("cannot declare publisher `{key}`"), e))?;
            Ok::<Pub, BridgeError>(Pub {
                key,
                publisher,
                endpoint: Endpoint::new(gid),
            })
        };
        let mut publishers = Vec::new();
        for pb in &binding.publishes {
            publishers.push(declare_pub(
                &mut graph,
                &pb.topic,
                pb.codec.message(),
                pb.qos,
            )?);
        }
        // Notices are JSON text in a std_msgs/String (ROS 2) or bare.
        let notice_codec = if ros {
            ros_codec("std_msgs/msg/String", &[("data", Type::String)])?
        } else {
            Codec::Raw(vec![Type::String])
        };
        let mut notices: Vec<Pub> = Vec::new();
        let mut calls = BTreeMap::new();
        for cb in &binding.calls {
            let key = keys::service_key(s, &cb.service, cb.srv.as_deref());
            let gid = match &cb.srv {
                Some(t) => graph.service(
                    &session,
                    binding,
                    Entity::Client,
                    &keys::qualify(&s.namespace, &cb.service),
                    t,
                )?,
                None => [0; 16],
            };
            let control = match &cb.control {
                None => None,
                Some(topic) => {
                    let k = keys::topic_key(s, topic, notice_codec.message().map(|m| &**m));
                    match notices.iter().position(|n| n.key == k) {
                        Some(i) => Some(i),
                        None => {
                            notices.push(declare_pub(
                                &mut graph,
                                topic,
                                notice_codec.message(),
                                Qos::DEFAULT,
                            )?);
                            Some(notices.len() - 1)
                        }
                    }
                }
            };
            let def = &module.externs[cb.ext.ix()];
            calls.insert(
                cb.ext,
                Arc::new(Call {
                    binding: cb.clone(),
                    key,
                    ret: def.ret,
                    endpoint: Endpoint::new(gid),
                    control,
                }),
            );
        }
        let mut services = Vec::new();
        for sb in &binding.serves {
            let key = keys::service_key(s, &sb.service, sb.srv.as_deref());
            if let Some(t) = &sb.srv {
                graph.service(
                    &session,
                    binding,
                    Entity::Server,
                    &keys::qualify(&s.namespace, &sb.service),
                    t,
                )?;
            }
            services.push(Service {
                binding: sb.clone(),
                key,
            });
        }
        let actions = Arc::new(Actions::open(&session, binding, &mut graph)?);
        // Over DDS the served actions are the DDS side's (the zenoh side's
        // binding has none).
        let action_servers = match &dds {
            Some(d) => d.action_servers(),
            None => Arc::new(Servers::open(&session, binding, &mut graph)?),
        };
        let rosout = if ros && s.rosout {
            let codec = rosout_codec()?;
            let m = codec.message().cloned();
            Some((
                declare_pub(&mut graph, "/rosout", m.as_ref(), ROSOUT_QOS)?,
                codec,
            ))
        } else {
            None
        };
        let retry = Retrier::start(session.clone(), shared.clone(), ros);
        let (tx, rx) = bounded(PUBLISH_QUEUE);
        Ok(Bridge {
            session,
            shared,
            ros,
            calls,
            publish_tx: Some(tx),
            publish_rx: Some(rx),
            served: Arc::new(Served::new(services, ros)),
            actions,
            action_servers,
            dds,
            queryables: Mutex::new(Vec::new()),
            publishers: Arc::new(publishers),
            publisher_thread: None,
            notices,
            notice_codec,
            rosout,
            retry,
            subscribers: Mutex::new(Vec::new()),
            graph,
        })
    }

    /// Declares the subscribers: from now on each message on a bound topic
    /// becomes an input handed to `inbound`, which takes it or says why
    /// not (a bounded queue's `try_send`) and must not block. Call once,
    /// when the VM can take inputs.
    ///
    /// # Errors
    /// zenoh could not declare a subscriber, or `start` ran before.
    pub fn start(
        &mut self,
        binding: &Binding,
        inbound: impl Fn(Input) -> Result<(), String> + Send + Sync + 'static,
    ) -> Result<(), BridgeError> {
        if self.shared.inbound.set(Box::new(inbound)).is_err() {
            return Err(BridgeError("the bridge was started already".into()));
        }
        if let Some(d) = &self.dds {
            return d.start(binding, &self.shared);
        }
        let s = &binding.session;
        let zerr =
            |what: &str, e: zenoh::Error| BridgeError(format!("{}: {what}: {e}", binding.file));
        let (session, shared, graph) = (&self.session, &self.shared, &mut self.graph);
        let mut token = |kind: Entity, topic: Option<(&str, &str, &str, Qos)>| {
            graph.declare(session, binding, kind, topic)
        };
        let mut subscribers = Vec::new();
        let mut subscribe = |topic: &str,
                             codec: Codec,
                             qos: Qos,
                             make: Box<dyn Fn(Vec<Value>) -> Option<Input> + Send + Sync>|
         -> Result<(), BridgeError> {
            let m = codec.message();
            let key = keys::topic_key(s, topic, m.map(|m| &**m));
            if let Some(m) = m {
                let name = keys::qualify(&s.namespace, topic);
                token(
                    Entity::Subscription,
                    Some((&name, &dds_name(&m.name), rihs::message_hash(m), qos)),
                )?;
            }
            let sh = shared.clone();
            let label = key.clone();
            let sub = advanced_subscriber(session, key.clone(), qos)
                .callback(move |sample| {
                    sh.counters.received.fetch_add(1, Relaxed);
                    match codec.decode(&sample.payload().to_bytes()) {
                        Ok(values) => match make(values) {
                            Some(input) => sh.send(input, &label),
                            None => {
                                sh.counters.bad_messages.fetch_add(1, Relaxed);
                                sh.problem(
                                    "message",
                                    &label,
                                    "fewer fields than the binding names".into(),
                                );
                            }
                        },
                        Err(e) => {
                            sh.counters.bad_messages.fetch_add(1, Relaxed);
                            sh.problem("message", &label, e);
                        }
                    }
                })
                .wait()
                .map_err(|e| zerr(&format!("cannot subscribe to `{key}`"), e))?;
            subscribers.push(sub);
            Ok(())
        };
        for sb in &binding.sensors {
            let sensor = sb.sensor;
            subscribe(
                &sb.topic,
                sb.codec.clone(),
                sb.qos,
                Box::new(move |mut v| v.pop().map(|x| Input::Sensor(sensor, x))),
            )?;
        }
        for eb in &binding.events {
            let event = eb.event;
            subscribe(
                &eb.topic,
                eb.codec.clone(),
                eb.qos,
                Box::new(move |v| Some(Input::Event(event, v))),
            )?;
        }
        self.subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(subscribers);
        let mut queryables = Vec::new();
        for (i, sv) in self.served.services.iter().enumerate() {
            let (served, sh) = (self.served.clone(), self.shared.clone());
            let q = self
                .session
                .declare_queryable(sv.key.clone())
                .complete(true)
                .callback(move |query| served.request(&sh, i, query))
                .wait()
                .map_err(|e| zerr(&format!("cannot serve `{}`", sv.key), e))?;
            queryables.push(q);
        }
        let zenoh_servers = if self.dds.is_some() {
            &[][..]
        } else {
            &self.action_servers.list[..]
        };
        for (i, sv) in zenoh_servers.iter().enumerate() {
            for (which, key) in sv.keys.iter().enumerate() {
                let (servers, sh) = (self.action_servers.clone(), self.shared.clone());
                let q = self
                    .session
                    .declare_queryable(key.clone())
                    .complete(true)
                    .callback(move |query| servers.query(&sh, i, which, query))
                    .wait()
                    .map_err(|e| zerr(&format!("cannot serve `{key}`"), e))?;
                queryables.push(q);
            }
        }
        self.queryables
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(queryables);
        let mut subs = Vec::new();
        for i in 0..self.actions.list.len() {
            let (feedback, status) = self.actions.topics(i);
            for (key, qos, is_status) in [
                (feedback.to_owned(), Qos::DEFAULT, false),
                (status.to_owned(), action::STATUS_QOS, true),
            ] {
                let (actions, sh) = (self.actions.clone(), self.shared.clone());
                let sub = advanced_subscriber(&self.session, key.clone(), qos)
                    .callback(move |sample| {
                        let p = sample.payload().to_bytes();
                        if is_status {
                            actions.status(&sh, i, &p);
                        } else {
                            actions.feedback(&sh, i, &p);
                        }
                    })
                    .wait()
                    .map_err(|e| zerr(&format!("cannot subscribe to `{key}`"), e))?;
                subs.push(sub);
            }
        }
        self.subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(subs);
        Ok(())
    }

    /// Links the binding's sync externs into `linker`: each call encodes
    /// its message on the calling thread and queues it for the publisher
    /// thread (started here); a full queue drops it, counted.
    pub fn link(&mut self, binding: &Binding, module: &Module, linker: &mut Linker) {
        let Some(tx) = self.publish_tx.clone() else {
            return;
        };
        if let Some(d) = self.dds.clone() {
            self.link_dds(&d, binding, module, linker, &tx);
        }
        // Over DDS the publications are the DDS side's (above).
        let publishes = if self.dds.is_some() {
            &[][..]
        } else {
            &binding.publishes[..]
        };
        for (i, pb) in publishes.iter().enumerate() {
            let def = &module.externs[pb.ext.ix()];
            let codec = pb.codec.clone();
            let tx = tx.clone();
            let sh = self.shared.clone();
            let name = def.name.clone();
            linker.func(&def.name, &def.params, def.ret, move |args| {
                let payload = match codec.encode(args) {
                    Ok(p) => p,
                    Err(e) => {
                        sh.counters.publish_failed.fetch_add(1, Relaxed);
                        sh.problem("publish", &name, e);
                        return Ok(Value::Int(0));
                    }
                };
                match tx.try_send(Out::Publish(i, payload)) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                        sh.counters.publish_dropped.fetch_add(1, Relaxed);
                        sh.problem("publish", &name, "the publish queue is full".into());
                    }
                }
                Ok(Value::Int(0))
            });
        }
        for c in self.calls.values() {
            linker.async_func(
                &module.externs[c.binding.ext.ix()].name,
                &module.externs[c.binding.ext.ix()].params,
                c.ret,
            );
        }
        for a in &self.actions.list {
            let def = &module.externs[a.binding.ext.ix()];
            linker.async_func(&def.name, &def.params, def.ret);
        }
        for s in &self.served.services {
            let def = &module.externs[s.binding.reply.ix()];
            let codec = s.binding.response.clone();
            let (tx, sh, name) = (tx.clone(), self.shared.clone(), def.name.clone());
            linker.func(&def.name, &def.params, def.ret, move |args| {
                let Some((Value::Int(id), rest)) = args.split_first() else {
                    return Ok(Value::Int(0));
                };
                if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
                    tx.try_send(Out::Answer(name.clone(), *id, codec.encode(rest)))
                {
                    // The request then gets an error reply at its timeout.
                    sh.counters.publish_dropped.fetch_add(1, Relaxed);
                    sh.problem("reply", &name, "the publish queue is full".into());
                }
                Ok(Value::Int(0))
            });
        }
        for (i, a) in self.action_servers.list.iter().enumerate() {
            let ends = [
                a.binding
                    .feedback
                    .as_ref()
                    .map(|f| (f.0, f.1.clone(), false)),
                Some((a.binding.result.0, a.binding.result.1.clone(), true)),
            ];
            for (ext, codec, is_result) in ends.into_iter().flatten() {
                let def = &module.externs[ext.ix()];
                let (tx, sh, name) = (tx.clone(), self.shared.clone(), def.name.clone());
                let servers = self.action_servers.clone();
                linker.func(&def.name, &def.params, def.ret, move |args| {
                    let Some((Value::Int(id), rest)) = args.split_first() else {
                        return Ok(Value::Int(0));
                    };
                    let id = *id;
                    let (sh2, servers) = (sh.clone(), servers.clone());
                    let job: Box<dyn FnOnce() + Send> = if is_result {
                        let ok = matches!(rest.first(), Some(Value::Int(1)));
                        let mut vals = vec![Value::Int(0)];
                        vals.extend(rest.iter().skip(1).cloned());
                        let payload = codec.encode(&vals);
                        Box::new(move || servers.result(&sh2, i, id, ok, payload))
                    } else {
                        let payload = codec.encode(rest);
                        Box::new(move || servers.feedback(&sh2, i, id, payload))
                    };
                    if tx.try_send(Out::Run(job)).is_err() {
                        sh.counters.publish_dropped.fetch_add(1, Relaxed);
                        sh.problem("publish", &name, "the publish queue is full".into());
                    }
                    Ok(Value::Int(0))
                });
            }
        }
        if let Some(rx) = self.publish_rx.take() {
            let pubs = self.publishers.clone();
            let served = self.served.clone();
            let sh = self.shared.clone();
            let ros = self.ros;
            self.publisher_thread = std::thread::Builder::new()
                .name("rpl-publish".into())
                .spawn(move || {
                    for out in rx {
                        let (i, payload) = match out {
                            Out::Publish(i, p) => (i, p),
                            Out::Answer(reply, id, payload) => {
                                served.answer(&sh, &reply, id, payload);
                                continue;
                            }
                            Out::Run(f) => {
                                f();
                                continue;
                            }
                        };
                        let p = &pubs[i];
                        let mut put = p.publisher.put(payload);
                        if let Some(a) = p.endpoint.next(ros) {
                            put = put.attachment(a);
                        }
                        match put.wait() {
                            Ok(()) => {
                                sh.counters.published.fetch_add(1, Relaxed);
                            }
                            Err(e) => {
                                sh.counters.publish_failed.fetch_add(1, Relaxed);
                                sh.problem("publish", &p.key, e.to_string());
                            }
                        }
                    }
                })
                .ok();
        }
    }

    /// The DDS side's externs: publications and served replies go out on
    /// the publisher thread, calls are DDS requests.
    fn link_dds(
        &self,
        d: &Arc<dds::Dds>,
        binding: &Binding,
        module: &Module,
        linker: &mut Linker,
        tx: &Sender<Out>,
    ) {
        let mut sends: Vec<(ExternId, Codec, bool, usize)> = binding
            .publishes
            .iter()
            .enumerate()
            .map(|(i, p)| (p.ext, p.codec.clone(), false, i))
            .collect();
        sends.extend(
            binding
                .serves
                .iter()
                .map(|sv| (sv.reply, sv.response.clone(), true, 0)),
        );
        for (ext, codec, is_reply, i) in sends {
            let def = &module.externs[ext.ix()];
            let (tx, sh, name, d) = (tx.clone(), self.shared.clone(), def.name.clone(), d.clone());
            linker.func(&def.name, &def.params, def.ret, move |args| {
                let (sh2, d2, name2) = (sh.clone(), d.clone(), name.clone());
                let job: Box<dyn FnOnce() + Send> = if is_reply {
                    let Some((Value::Int(id), rest)) = args.split_first() else {
                        return Ok(Value::Int(0));
                    };
                    let (id, payload) = (*id, codec.encode(rest));
                    Box::new(move || d2.answer(&sh2, &name2, id, payload))
                } else {
                    match codec.encode(args) {
                        Ok(p) => Box::new(move || d2.publish(&sh2, i, p)),
                        Err(e) => {
                            sh.counters.publish_failed.fetch_add(1, Relaxed);
                            sh.problem("publish", &name, e);
                            return Ok(Value::Int(0));
                        }
                    }
                };
                if tx.try_send(Out::Run(job)).is_err() {
                    sh.counters.publish_dropped.fetch_add(1, Relaxed);
                    sh.problem("publish", &name, "the publish queue is full".into());
                }
                Ok(Value::Int(0))
            });
        }
        let exts = binding.calls.iter().map(|c| c.ext);
        for ext in exts.chain(binding.actions.iter().map(|a| a.ext)) {
            let def = &module.externs[ext.ix()];
            linker.async_func(&def.name, &def.params, def.ret);
        }
    }

    /// Starts the async calls of a tick: one query each, whose reply (or
    /// failure, or timeout) comes back through `inbound`.
    pub fn call(&self, calls: &[AsyncCall]) {
        self.served.expire(&self.shared);
        if let Some(d) = &self.dds {
            for c in calls {
                self.shared.counters.calls.fetch_add(1, Relaxed);
                if self.admit(c.ticket, c.ext, "dds") {
                    d.call(&self.shared, c.ext, c.ticket, &c.args);
                }
            }
            return;
        }
        for c in calls {
            if let Some(i) = self.actions.of_extern(c.ext) {
                self.shared.counters.calls.fetch_add(1, Relaxed);
                let label = self.actions.list[i].binding.action.clone();
                if self.admit(c.ticket, c.ext, &label) {
                    self.actions.start(
                        &self.session,
                        &self.shared,
                        &self.retry.tx,
                        i,
                        c.ticket,
                        c.args.clone(),
                    );
                }
                continue;
            }
            let Some(call) = self.calls.get(&c.ext) else {
                continue;
            };
            self.shared.counters.calls.fetch_add(1, Relaxed);
            if !self.admit(c.ticket, c.ext, &call.key) {
                continue;
            }
            let payload = match call.binding.request.encode(&c.args) {
                Ok(p) => p,
                Err(e) => {
                    self.shared.complete(
                        c.ticket,
                        Err(format!(
                            "the request to `{}` does not encode: {e}",
                            call.key
                        )),
                        &call.key,
                    );
                    continue;
                }
            };
            let now = Instant::now();
            let query = Arc::new(Query {
                ticket: c.ticket,
                call: call.clone(),
                payload,
                wait_until: now + Duration::from_millis(call.binding.wait_ms),
                retry: self.retry.tx.clone(),
            });
            send_query(&self.session, &self.shared, self.ros, query);
        }
    }

    /// Tells the far side of each call in `tickets` that is still in
    /// flight (`cancel`, `pause` or `resume`) on its `control` topic, and
    /// forgets cancelled calls, so that a late reply is dropped (counted),
    /// not delivered. Calls that completed are not told anything.
    pub fn notify(&self, action: &str, tickets: &[Ticket]) {
        if let (Some(d), "cancel") = (&self.dds, action) {
            d.forget(tickets);
        }
        for &t in tickets {
            let ext = {
                let mut out = self
                    .shared
                    .outstanding
                    .lock()
                    .unwrap_or_else(|e| e.into_inner());
                if action == "cancel" {
                    out.remove(&t)
                } else {
                    out.get(&t).copied()
                }
            };
            if let (Some(d), Some(x)) = (&self.dds, ext) {
                d.notify(&self.shared, action, t, x);
                continue;
            }
            if ext.is_some_and(|x| self.actions.of_extern(x).is_some()) {
                self.actions
                    .notify(&self.session, &self.shared, &self.retry.tx, action, t);
                continue;
            }
            let Some(call) = ext.and_then(|x| self.calls.get(&x)) else {
                continue;
            };
            let Some(n) = call.control.and_then(|i| self.notices.get(i)) else {
                continue;
            };
            let text = serde_json::json!({ "ticket": t, "action": action, "service": call.binding.service }).to_string();
            let payload = match &self.notice_codec {
                Codec::Raw(_) => text.into_bytes(),
                codec => match codec.encode(&[Value::from(text.as_str())]) {
                    Ok(p) => p,
                    Err(e) => {
                        self.shared.problem("notice", &n.key, e);
                        continue;
                    }
                },
            };
            let mut put = n.publisher.put(payload);
            if let Some(a) = n.endpoint.next(self.ros) {
                put = put.attachment(a);
            }
            match put.wait() {
                Ok(()) => {
                    self.shared.counters.notices.fetch_add(1, Relaxed);
                }
                Err(e) => self.shared.problem("notice", &n.key, e.to_string()),
            }
        }
    }

    /// With `use_sim_time`, subscribes to `/clock` (`rosgraph_msgs/msg/Clock`,
    /// best effort, keep last 1, as rclcpp's clock subscription) and hands
    /// each reading, in µs, to `on_clock`, which says whether it took it (a
    /// reading that goes backwards is refused: dropped, counted, traced).
    /// Call it right after [`Bridge::open`]: the run waits for the first
    /// reading to know its start.
    ///
    /// # Errors
    /// zenoh could not subscribe or declare the token.
    pub fn follow_clock(
        &mut self,
        binding: &Binding,
        on_clock: impl Fn(i64) -> bool + Send + Sync + 'static,
    ) -> Result<(), BridgeError> {
        let s = &binding.session;
        if !s.use_sim_time {
            return Ok(());
        }
        let codec = ros_codec("rosgraph_msgs/msg/Clock", &[("clock", Type::Duration)])?;
        let on_clock: OnClock = Arc::new(on_clock);
        if let Some(d) = &self.dds {
            return d.follow_clock(&binding.file, &self.shared, codec, on_clock);
        }
        let Some(m) = codec.message().cloned() else {
            return Ok(());
        };
        let key = keys::topic_key(s, "/clock", Some(&m));
        self.graph.topic(
            &self.session,
            binding,
            Entity::Subscription,
            "/clock",
            &m,
            CLOCK_QOS,
        )?;
        let sh = self.shared.clone();
        let label = key.clone();
        let sub = advanced_subscriber(&self.session, key.clone(), CLOCK_QOS)
            .callback(move |sample| {
                clock_reading(
                    &sh,
                    &label,
                    &codec,
                    &sample.payload().to_bytes(),
                    &*on_clock,
                );
            })
            .wait()
            .map_err(|e| {
                BridgeError(format!(
                    "{}: cannot subscribe to `{key}`: {e}",
                    binding.file
                ))
            })?;
        self.subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(sub);
        Ok(())
    }

    /// Takes a call in flight into the bounded call map, or fails it at
    /// once when [`MAX_IN_FLIGHT`] are out already.
    fn admit(&self, ticket: Ticket, ext: ExternId, label: &str) -> bool {
        let room = {
            let mut out = self
                .shared
                .outstanding
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            let room = out.len() < MAX_IN_FLIGHT;
            if room {
                out.insert(ticket, ext);
            }
            room
        };
        if !room {
            self.shared.counters.calls_failed.fetch_add(1, Relaxed);
            self.shared.send(
                Input::Complete(
                    ticket,
                    Err(format!(
                        "`{label}` not called: {MAX_IN_FLIGHT} calls are in flight already"
                    )),
                ),
                label,
            );
        }
        room
    }

    /// The goals' status changes since the last take, oldest first.
    pub fn take_notes(&self) -> Vec<GoalNote> {
        std::mem::take(&mut *self.shared.notes.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// The calls still in flight, oldest ticket first.
    pub fn in_flight(&self) -> Vec<Ticket> {
        self.shared
            .outstanding
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .keys()
            .copied()
            .collect()
    }

    /// Cancels every call still in flight (at shutdown): each is told on
    /// its `control` topic, and a reply that comes later is dropped.
    pub fn cancel_in_flight(&self) {
        let open = self.in_flight();
        self.notify("cancel", &open);
    }

    /// How many zenoh routers and peers this session reaches now. 0 a few
    /// seconds after the start means nothing will flow.
    pub fn reached(&self) -> usize {
        if let Some(d) = &self.dds {
            return d.reached();
        }
        let info = self.session.info();
        info.routers_zid().wait().count() + info.peers_zid().wait().count()
    }

    /// Publishes a `log` line on `/rosout` (`rcl_interfaces/msg/Log`, level
    /// INFO), stamped `stamp_us` after the Unix epoch, if the binding asks
    /// for it. A line that cannot go is counted as a failed publish.
    pub fn rosout(&self, stamp_us: i64, node: &str, text: &str) {
        if let Some(d) = &self.dds {
            return d.rosout(&self.shared, &rosout_values(stamp_us, node, text));
        }
        let Some((p, codec)) = &self.rosout else {
            return;
        };
        let values = rosout_values(stamp_us, node, text);
        let sent = codec.encode(&values).and_then(|payload| {
            let mut put = p.publisher.put(payload);
            if let Some(a) = p.endpoint.next(self.ros) {
                put = put.attachment(a);
            }
            put.wait().map_err(|e| e.to_string())
        });
        match sent {
            Ok(()) => {
                self.shared.counters.published.fetch_add(1, Relaxed);
            }
            Err(e) => {
                self.shared.counters.publish_failed.fetch_add(1, Relaxed);
                self.shared.problem("publish", &p.key, e);
            }
        }
    }

    /// Undeclares the subscribers: no more inputs come in. Call it before
    /// stopping the VM, so that no message arrives to a run that ended.
    pub fn stop_receiving(&self) {
        if let Some(d) = &self.dds {
            d.stop();
        }
        self.subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
        self.queryables
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// The counters so far.
    pub fn stats(&self) -> BridgeStats {
        let c = &self.shared.counters;
        BridgeStats {
            received: c.received.load(Relaxed),
            bad_messages: c.bad_messages.load(Relaxed),
            inputs_dropped: c.inputs_dropped.load(Relaxed),
            published: c.published.load(Relaxed),
            publish_dropped: c.publish_dropped.load(Relaxed),
            publish_failed: c.publish_failed.load(Relaxed),
            calls: c.calls.load(Relaxed),
            replies: c.replies.load(Relaxed),
            calls_failed: c.calls_failed.load(Relaxed),
            late_replies: c.late_replies.load(Relaxed),
            notices: c.notices.load(Relaxed),
            problems_unreported: c.problems_unreported.load(Relaxed),
            clock_messages: c.clock_messages.load(Relaxed),
            requests: c.requests.load(Relaxed),
            answered: c.answered.load(Relaxed),
            requests_failed: c.requests_failed.load(Relaxed),
            answers_unknown: c.answers_unknown.load(Relaxed),
        }
    }

    /// The problems since the last take, oldest first.
    pub fn take_problems(&self) -> Vec<Problem> {
        std::mem::take(
            &mut *self
                .shared
                .problems
                .lock()
                .unwrap_or_else(|e| e.into_inner()),
        )
    }

    /// The session's zenoh id.
    pub fn zid(&self) -> String {
        if let Some(d) = &self.dds {
            return format!("DDS participant {}", d.id());
        }
        self.session.zid().to_string()
    }

    /// Publishes what is queued, undeclares everything and closes the
    /// session. Call it after the VM has stopped (no more sync calls).
    pub fn close(mut self) {
        self.publish_tx = None;
        // The linker's closures hold senders too; they went with the VM.
        if let Some(t) = self.publisher_thread.take() {
            let _ = t.join();
        }
        // The last answers went out with the publisher thread.
        self.served.refuse_all(&self.shared);
        self.action_servers.abort_all(&self.shared);
        self.retry.stop();
        let _ = self.session.close().wait();
    }
}
