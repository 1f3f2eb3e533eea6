//! ROS 2 over DDS (`protocol = "ros2-dds"`), for robots on the default
//! middleware, with rustdds underneath (docs/ros2.md says why). The
//! conventions are the rmw implementations': topics `rt/<name>`, types
//! `pkg::msg::dds_::Name_`, XCDR1 with its encapsulation header, the QoS
//! mapped one to one, services as `rq/<name>Request` and `rr/<name>Reply`
//! with rmw_cyclonedds's request header (the client's 8-byte id and a
//! sequence number) before the message, which the reply echoes.
//!
//! The bindings, plans and codecs are the zenoh bridge's; what differs is
//! the wire. One thread takes every reader's samples (every
//! [`IDLE_POLL`] when all are idle) and hands them on as the zenoh
//! callbacks do; writes happen on the publisher thread, never on the tick.
//!
//! Actions the program calls are rcl_action's three services and two
//! topics over the same conventions (`action.rs`).
//!
//! `/rosout`, `/clock` (`use_sim_time`) and `control` topics are topics
//! like the others; `wait_ms` waits for discovery to find the server's
//! request reader. Served actions are the zenoh bridge's goal book over
//! DDS writers (`serve_action.rs`).

mod action;
mod serve_action;

use super::action_server::{Asker, Servers};
use super::{BridgeError, OnClock, Shared, MAX_IN_FLIGHT};
use crate::binding::{Binding, CallBinding, ServeBinding};
use crate::codec::Codec;
use crate::iface::dds_name;
use crate::keys;
use crate::qos::Qos;
use rpl_bytecode::ids::{EventId, ExternId, SensorId};
use rpl_bytecode::Value;
use rpl_vm::{Input, Ticket};
use rustdds::bytes::Bytes;
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, RTPSEntity,
    RepresentationIdentifier, TopicKind,
};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long the reader thread sleeps when no reader had a sample: the
/// most it adds to a message's latency (BENCHMARKS.md, "ROS 2 over DDS").
const IDLE_POLL: Duration = Duration::from_micros(200);

/// How often discovery's new endpoints are checked for their type hash,
/// and for the servers that calls with `wait_ms` wait for.
const DISCOVERY_CHECK_EVERY: Duration = Duration::from_millis(20);

/// A payload as the codecs see it: the 4-byte encapsulation header, then
/// the body. rustdds carries the representation separately; the adapter
/// below moves the header between the two.
#[derive(Clone, Debug)]
pub struct Raw(pub Vec<u8>);

/// rustdds's (de)serializer for [`Raw`]: the bytes as they are.
pub struct RawAdapter;

#[derive(Clone)]
pub struct RawDecoder;

impl rustdds::no_key::SerializerAdapter<Raw> for RawAdapter {
    type Error = std::io::Error;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &Raw) -> Result<Bytes, Self::Error> {
        Ok(Bytes::copy_from_slice(value.0.get(4..).unwrap_or_default()))
    }
}

impl rustdds::no_key::DeserializerAdapter<Raw> for RawAdapter {
    type Error = std::io::Error;
    type Decoded = Raw;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(decoded: Raw) -> Raw {
        decoded
    }
}

impl<'de> rustdds::no_key::Decode<'de, Raw> for RawDecoder {
    type Error = std::io::Error;
    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<Raw, Self::Error> {
        let le = encoding == RepresentationIdentifier::CDR_LE;
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend([0, u8::from(le), 0, 0]);
        v.extend_from_slice(input);
        Ok(Raw(v))
    }
}

impl rustdds::no_key::DefaultDecoder<Raw> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: Self::Decoder = RawDecoder;
}

type Writer = DataWriter<Raw, RawAdapter>;
type Reader = DataReader<Raw, RawAdapter>;

/// A binding's QoS as DDS policies (the rmw implementations map them one
/// to one).
fn policies(q: Qos) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(if q.reliable {
            Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            }
        } else {
            Reliability::BestEffort
        })
        .durability(if q.transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(match q.depth {
            Some(n) => History::KeepLast { depth: n as i32 },
            None => History::KeepAll,
        })
        .build()
}

/// `/robot1/battery` → `rt/robot1/battery`.
fn dds_topic(prefix: &str, namespace: &str, name: &str) -> String {
    format!(
        "{prefix}/{}",
        keys::qualify(namespace, name).trim_start_matches('/')
    )
}

/// `pkg/srv/Name` and `Request`/`Response` → `pkg::srv::dds_::Name_Request_`.
fn srv_part(srv_name: &str, part: &str) -> String {
    let d = dds_name(srv_name);
    format!("{}{part}_", d)
}

/// What runs the DDS side of a live run.
pub(super) struct Dds {
    participant: DomainParticipant,
    /// The publishing externs' writers, by publish index.
    pub(super) writers: Vec<(String, Writer)>,
    /// The service clients, by extern.
    clients: BTreeMap<ExternId, Client>,
    /// The actions the program calls, and their goals.
    actions: action::DdsActions,
    /// The actions the program serves, and per server its three request
    /// topics and types.
    action_servers: Arc<Servers>,
    server_requests: Vec<serve_action::Requests>,
    /// The served services' reply writers.
    servers: Vec<(String, Writer)>,
    readers: Mutex<Vec<(String, Reader, Route)>>,
    /// Requests in flight, by (client id, sequence).
    waiting: Mutex<BTreeMap<(u64, i64), Waiting>>,
    /// Served requests waiting for the program, by id.
    served: Mutex<BTreeMap<u64, ServedRequest>>,
    next_served: AtomicU64,
    /// `/rosout`'s writer, codec and topic, when the binding asks for it.
    rosout: Option<(Writer, Codec, String)>,
    /// The calls' control topics (`std_msgs/String` notices), and which
    /// extern's call uses which.
    notice: Codec,
    controls: Vec<(String, Writer)>,
    control_of: BTreeMap<ExternId, usize>,
    subscriber: rustdds::Subscriber,
    /// `/clock`'s thread, with `use_sim_time` (`follow_clock`).
    clock: Mutex<Option<std::thread::JoinHandle<()>>>,
    /// Calls with `wait_ms` whose server discovery has not found yet.
    pending: Mutex<Vec<Pending>>,
    /// Our topics' type hashes, to check the peers' against (`check_types`).
    hashes: BTreeMap<String, (String, String)>,
    /// The peers' endpoints checked already, by GUID.
    checked: Mutex<std::collections::BTreeSet<rustdds::GUID>>,
    stop: Arc<AtomicBool>,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

/// A request in flight: the call's ticket, the deadline and what its
/// reply is for.
struct Waiting {
    ticket: Ticket,
    deadline: Instant,
    then: Then,
}

/// A call waiting for its server to appear (`wait_ms`).
struct Pending {
    ticket: Ticket,
    ext: ExternId,
    args: Vec<Value>,
    /// The request topic whose reader must appear.
    topic: String,
    until: Instant,
}

/// What a reply answers.
#[derive(Clone, Copy)]
enum Then {
    /// The call of the service bound to this extern.
    Call(ExternId),
    /// The goal of action `.0`'s attempt `.1`.
    Goal(usize, u32),
    /// The result of action `.0`'s attempt `.1`.
    Result(usize, u32),
    /// A cancel of action `.0`'s goal.
    Cancel(usize),
}
/// A served request: the service, the client id and sequence to echo, and
/// its deadline.
type ServedRequest = (usize, u64, i64, Instant);

struct Client {
    binding: CallBinding,
    req: Requester,
}

/// One service's request side: the writer, the request header's client
/// id (distinct per client), and the next sequence number.
struct Requester {
    topic: String,
    writer: Writer,
    id: u64,
    seq: AtomicU64,
}

/// Where a reader's samples go.
enum Route {
    Sensor(SensorId, Codec),
    Event(EventId, Codec),
    /// Replies to the requester with this client id.
    Reply(u64),
    /// Action `.0`'s feedback.
    Feedback(usize),
    /// Action `.0`'s status array.
    Status(usize),
    /// Requests to served service `.0`.
    Request(usize, ServeBinding),
    /// Requests to service `.1` of served action `.0`.
    ActionRequest(usize, usize),
}

impl Dds {
    /// The participant on the binding's domain, and its writers.
    ///
    /// # Errors
    /// A domain id DDS cannot use, or rustdds refusing an entity.
    pub(super) fn open(binding: &Binding) -> Result<Dds, BridgeError> {
        let s = &binding.session;
        let err = |what: String| BridgeError(format!("{}: DDS: {what}", binding.file));
        // RTPS's port mapping (7400 + 250 × domain + …) fits a u16 port up
        // to domain 232.
        let domain = u16::try_from(s.domain)
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| {
                err(format!(
                    "domain {} is not a DDS domain id (0 to 232)",
                    s.domain
                ))
            })?;
        let participant = DomainParticipantBuilder::new(domain)
            .build()
            .map_err(|e| err(format!("cannot join domain {domain}: {e:?}")))?;
        let publisher = participant
            .create_publisher(&QosPolicies::qos_none())
            .map_err(|e| err(format!("{e:?}")))?;
        let writer = |topic: &str, ty: &str, q: Qos| -> Result<Writer, BridgeError> {
            let qos = policies(q);
            let t = participant
                .create_topic(topic.to_owned(), ty.to_owned(), &qos, TopicKind::NoKey)
                .map_err(|e| err(format!("topic `{topic}`: {e:?}")))?;
            publisher
                .create_datawriter_no_key::<Raw, RawAdapter>(&t, Some(qos))
                .map_err(|e| err(format!("writer `{topic}`: {e:?}")))
        };
        let mut writers = Vec::new();
        for pb in &binding.publishes {
            let m = pb
                .codec
                .message()
                .ok_or_else(|| err("a topic without a type".into()))?;
            let topic = dds_topic("rt", &s.namespace, &pb.topic);
            writers.push((topic.clone(), writer(&topic, &dds_name(&m.name), pb.qos)?));
        }
        // The client ids of rmw_cyclonedds's request header: from the
        // participant's GUID, so that they differ between participants,
        // and one per requester.
        let base = {
            let g = format!("{:?}", participant.guid());
            let b = keys::gid(&g);
            u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
        };
        let mut n_requesters = 0u64;
        let mut requester = |name: &str, srv: &str| -> Result<Requester, BridgeError> {
            let topic = format!("{}Request", dds_topic("rq", &s.namespace, name));
            let w = writer(&topic, &srv_part(srv, "Request"), Qos::DEFAULT)?;
            n_requesters += 1;
            Ok(Requester {
                topic,
                writer: w,
                id: base ^ n_requesters,
                seq: AtomicU64::new(1),
            })
        };
        let mut clients = BTreeMap::new();
        for cb in &binding.calls {
            let t = cb
                .srv
                .as_ref()
                .ok_or_else(|| err("a service without a type".into()))?;
            let req = requester(&cb.service, &t.name)?;
            clients.insert(
                cb.ext,
                Client {
                    binding: cb.clone(),
                    req,
                },
            );
        }
        let actions = action::DdsActions::open(binding, &base.to_string(), &mut requester)?;
        // rcl's /rosout, and the calls' control topics (std_msgs/String).
        let rosout = match s.rosout {
            false => None,
            true => {
                let codec = super::rosout_codec()?;
                let ty = codec
                    .message()
                    .map(|m| dds_name(&m.name))
                    .unwrap_or_default();
                let topic = dds_topic("rt", "", "/rosout");
                Some((writer(&topic, &ty, super::ROSOUT_QOS)?, codec, topic))
            }
        };
        let notice = super::ros_codec(
            "std_msgs/msg/String",
            &[("data", rpl_bytecode::Type::String)],
        )?;
        let mut controls: Vec<(String, Writer)> = Vec::new();
        let mut control_of = BTreeMap::new();
        for cb in &binding.calls {
            let Some(c) = &cb.control else { continue };
            let topic = dds_topic("rt", &s.namespace, c);
            let i = match controls.iter().position(|(t, _)| *t == topic) {
                Some(i) => i,
                None => {
                    let ty = notice
                        .message()
                        .map(|m| dds_name(&m.name))
                        .unwrap_or_default();
                    controls.push((topic.clone(), writer(&topic, &ty, Qos::DEFAULT)?));
                    controls.len() - 1
                }
            };
            control_of.insert(cb.ext, i);
        }
        let (action_servers, server_requests) = serve_action::open(binding, &writer)?;
        let subscriber = participant
            .create_subscriber(&QosPolicies::qos_none())
            .map_err(|e| err(format!("{e:?}")))?;
        let mut servers = Vec::new();
        for sb in &binding.serves {
            let t = sb
                .srv
                .as_ref()
                .ok_or_else(|| err("a service without a type".into()))?;
            let topic = format!("{}Reply", dds_topic("rr", &s.namespace, &sb.service));
            servers.push((
                topic.clone(),
                writer(&topic, &srv_part(&t.name, "Response"), Qos::DEFAULT)?,
            ));
        }
        Ok(Dds {
            participant,
            writers,
            clients,
            actions,
            action_servers: Arc::new(action_servers),
            server_requests,
            servers,
            readers: Mutex::new(Vec::new()),
            waiting: Mutex::new(BTreeMap::new()),
            served: Mutex::new(BTreeMap::new()),
            next_served: AtomicU64::new(1),
            hashes: topic_hashes(binding),
            rosout,
            notice,
            controls,
            control_of,
            subscriber,
            clock: Mutex::new(None),
            pending: Mutex::new(Vec::new()),
            checked: Mutex::new(std::collections::BTreeSet::new()),
            stop: Arc::new(AtomicBool::new(false)),
            thread: Mutex::new(None),
        })
    }

    /// The readers, and the thread that takes their samples.
    ///
    /// # Errors
    /// rustdds refusing a reader.
    pub(super) fn start(
        self: &Arc<Self>,
        binding: &Binding,
        shared: &Arc<Shared>,
    ) -> Result<(), BridgeError> {
        let s = &binding.session;
        let err = |what: String| BridgeError(format!("{}: DDS: {what}", binding.file));
        let reader = |topic: &str, ty: &str, q: Qos| self.reader(&binding.file, topic, ty, q);
        let mut readers = Vec::new();
        for sb in &binding.sensors {
            let m = sb
                .codec
                .message()
                .ok_or_else(|| err("a topic without a type".into()))?;
            let topic = dds_topic("rt", &s.namespace, &sb.topic);
            let r = reader(&topic, &dds_name(&m.name), sb.qos)?;
            readers.push((topic, r, Route::Sensor(sb.sensor, sb.codec.clone())));
        }
        for eb in &binding.events {
            let m = eb
                .codec
                .message()
                .ok_or_else(|| err("a topic without a type".into()))?;
            let topic = dds_topic("rt", &s.namespace, &eb.topic);
            let r = reader(&topic, &dds_name(&m.name), eb.qos)?;
            readers.push((topic, r, Route::Event(eb.event, eb.codec.clone())));
        }
        let mut replies = |name: &str, srv: &str, id: u64| -> Result<(), BridgeError> {
            let topic = format!("{}Reply", dds_topic("rr", &s.namespace, name));
            let r = reader(&topic, &srv_part(srv, "Response"), Qos::DEFAULT)?;
            readers.push((topic, r, Route::Reply(id)));
            Ok(())
        };
        for c in self.clients.values() {
            let t = c
                .binding
                .srv
                .as_ref()
                .ok_or_else(|| err("a service without a type".into()))?;
            replies(&c.binding.service, &t.name, c.req.id)?;
        }
        for (name, srv, id) in self.actions.replies() {
            replies(&name, &srv, id)?;
        }
        for (i, (topic, ty, qos)) in self.actions.topics(&s.namespace).into_iter().enumerate() {
            let r = reader(&topic, &ty, qos)?;
            let route = if i % 2 == 0 {
                Route::Feedback(i / 2)
            } else {
                Route::Status(i / 2)
            };
            readers.push((topic, r, route));
        }
        for (i, sb) in binding.serves.iter().enumerate() {
            let t = sb
                .srv
                .as_ref()
                .ok_or_else(|| err("a service without a type".into()))?;
            let topic = format!("{}Request", dds_topic("rq", &s.namespace, &sb.service));
            let r = reader(&topic, &srv_part(&t.name, "Request"), Qos::DEFAULT)?;
            readers.push((topic, r, Route::Request(i, sb.clone())));
        }
        for (i, services) in self.server_requests.iter().enumerate() {
            for (which, (topic, ty)) in services.iter().enumerate() {
                let r = reader(topic, ty, Qos::DEFAULT)?;
                readers.push((topic.clone(), r, Route::ActionRequest(i, which)));
            }
        }
        *self.readers.lock().unwrap_or_else(|e| e.into_inner()) = readers;
        let (me, sh, stop) = (self.clone(), shared.clone(), self.stop.clone());
        let t = std::thread::Builder::new()
            .name("rpl-dds".into())
            .spawn(move || {
                let mut checked_at = Instant::now();
                while !stop.load(Relaxed) {
                    if !me.take_all(&sh) {
                        std::thread::sleep(IDLE_POLL);
                    }
                    me.expire(&sh);
                    if checked_at.elapsed() >= DISCOVERY_CHECK_EVERY {
                        me.check_types(&sh);
                        me.send_pending(&sh);
                        checked_at = Instant::now();
                    }
                }
            })
            .map_err(|e| err(e.to_string()))?;
        *self.thread.lock().unwrap_or_else(|e| e.into_inner()) = Some(t);
        Ok(())
    }

    /// Takes every sample waiting; whether there was one.
    fn take_all(&self, sh: &Shared) -> bool {
        let mut any = false;
        let mut readers = self.readers.lock().unwrap_or_else(|e| e.into_inner());
        for (topic, r, route) in readers.iter_mut() {
            loop {
                let sample = match r.take_next_sample() {
                    Ok(Some(s)) => s.into_value(),
                    Ok(None) => break,
                    Err(e) => {
                        sh.counters.bad_messages.fetch_add(1, Relaxed);
                        sh.problem("message", topic, format!("{e:?}"));
                        break;
                    }
                };
                any = true;
                self.route(sh, topic, route, sample.0);
            }
        }
        any
    }

    fn route(&self, sh: &Shared, topic: &str, route: &Route, payload: Vec<u8>) {
        let bad = |why: String| {
            sh.counters.bad_messages.fetch_add(1, Relaxed);
            sh.problem("message", topic, why);
        };
        match route {
            Route::Sensor(sensor, codec) => {
                sh.counters.received.fetch_add(1, Relaxed);
                match codec.decode(&payload) {
                    Ok(mut v) => match v.pop() {
                        Some(x) => sh.send(Input::Sensor(*sensor, x), topic),
                        None => bad("no value".into()),
                    },
                    Err(e) => bad(e),
                }
            }
            Route::Event(event, codec) => {
                sh.counters.received.fetch_add(1, Relaxed);
                match codec.decode(&payload) {
                    Ok(v) => sh.send(Input::Event(*event, v), topic),
                    Err(e) => bad(e),
                }
            }
            Route::Reply(id) => {
                let Some((rid, seq, body)) = split_header(&payload) else {
                    return bad("a reply shorter than its request header".into());
                };
                if rid != *id {
                    return; // another client's reply: the topic is shared
                }
                let waiting = self
                    .waiting
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .remove(&(rid, seq));
                let Some(w) = waiting else {
                    sh.counters.late_replies.fetch_add(1, Relaxed);
                    return sh.problem("reply", topic, format!("request {seq} is not waiting"));
                };
                self.replied(sh, topic, w, &body);
            }
            Route::Feedback(i) => self.actions.feedback(sh, *i, topic, &payload),
            Route::ActionRequest(i, which) => {
                let Some((cid, seq, body)) = split_header(&payload) else {
                    sh.counters.requests_failed.fetch_add(1, Relaxed);
                    return sh.problem("request", topic, "shorter than its request header".into());
                };
                self.action_servers
                    .request(sh, *i, *which, &body, Asker::Dds(cid, seq));
            }
            Route::Status(i) => self.actions.status(sh, *i, topic, &payload),
            Route::Request(i, sb) => {
                sh.counters.requests.fetch_add(1, Relaxed);
                let Some((cid, seq, body)) = split_header(&payload) else {
                    sh.counters.requests_failed.fetch_add(1, Relaxed);
                    return sh.problem("request", topic, "shorter than its request header".into());
                };
                let values = match sb.request.decode(&body) {
                    Ok(v) => v,
                    Err(e) => {
                        sh.counters.requests_failed.fetch_add(1, Relaxed);
                        return sh.problem(
                            "request",
                            topic,
                            format!("the request does not decode: {e}"),
                        );
                    }
                };
                let id = self.next_served.fetch_add(1, Relaxed);
                {
                    let mut w = self.served.lock().unwrap_or_else(|e| e.into_inner());
                    if w.len() >= super::serve::MAX_WAITING {
                        sh.counters.requests_failed.fetch_add(1, Relaxed);
                        return sh.problem(
                            "request",
                            topic,
                            "too many requests are waiting".into(),
                        );
                    }
                    let deadline = Instant::now() + Duration::from_millis(sb.timeout_ms);
                    w.insert(id, (*i, cid, seq, deadline));
                }
                let mut args = vec![Value::Int(id as i64)];
                args.extend(values);
                if let Err(why) = sh.try_send(Input::Event(sb.event, args)) {
                    self.served
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .remove(&id);
                    sh.counters.requests_failed.fetch_add(1, Relaxed);
                    sh.problem(
                        "request",
                        topic,
                        format!("the program cannot take it: {why}"),
                    );
                }
            }
        }
    }

    /// Fails calls past their timeout and forgets served requests past
    /// theirs (DDS has no error reply: the client times out).
    fn expire(&self, sh: &Shared) {
        let now = Instant::now();
        let late: Vec<Waiting> = {
            let mut w = self.waiting.lock().unwrap_or_else(|e| e.into_inner());
            let keys: Vec<(u64, i64)> = w
                .iter()
                .filter(|(_, v)| v.deadline <= now)
                .map(|(k, _)| *k)
                .collect();
            keys.iter().filter_map(|k| w.remove(k)).collect()
        };
        for w in late {
            match w.then {
                Then::Call(ext) => {
                    if let Some(c) = self.clients.get(&ext) {
                        let why = format!(
                            "no reply from `{}` within {} ms",
                            c.req.topic, c.binding.timeout_ms
                        );
                        sh.complete(w.ticket, Err(why), &c.req.topic);
                    }
                }
                then => self.actions.expired(sh, w.ticket, then),
            }
        }
        let mut w = self.served.lock().unwrap_or_else(|e| e.into_inner());
        let gone: Vec<u64> = w
            .iter()
            .filter(|(_, v)| v.3 <= now)
            .map(|(k, _)| *k)
            .collect();
        for id in gone {
            w.remove(&id);
            sh.counters.requests_failed.fetch_add(1, Relaxed);
            sh.problem(
                "request",
                "dds",
                format!("request {id} was not answered in time"),
            );
        }
    }

    /// Sends a call's request, or an action call's goal (from the output
    /// reader's thread); false if `ext` is bound to neither.
    pub(super) fn call(&self, sh: &Shared, ext: ExternId, ticket: Ticket, args: &[Value]) -> bool {
        let wait = match (self.actions.of_extern(ext), self.clients.get(&ext)) {
            (Some(i), _) => self.actions.wait(i),
            (None, Some(c)) => (c.binding.wait_ms, c.req.topic.clone()),
            (None, None) => return false,
        };
        if wait.0 > 0 && !self.server_seen(&wait.1) {
            self.pending
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(Pending {
                    ticket,
                    ext,
                    args: args.to_vec(),
                    topic: wait.1,
                    until: Instant::now() + Duration::from_millis(wait.0),
                });
            return true;
        }
        self.call_now(sh, ext, ticket, args);
        true
    }

    /// Whether discovery has found a reader of request topic `topic` (a
    /// server) in another participant.
    fn server_seen(&self, topic: &str) -> bool {
        let me = self.participant.guid().prefix;
        self.participant.discovered_readers().iter().any(|r| {
            r.reader_proxy.remote_reader_guid.prefix != me
                && r.subscription_topic_data.topic_name() == topic
        })
    }

    /// Sends the waiting calls whose server appeared, and fails those
    /// whose `wait_ms` passed: the server is not available.
    fn send_pending(&self, sh: &Shared) {
        let now = Instant::now();
        let ready: Vec<(Pending, bool)> = {
            let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
            if p.is_empty() {
                return;
            }
            let all = std::mem::take(&mut *p);
            let mut out = Vec::new();
            for w in all {
                let seen = self.server_seen(&w.topic);
                if seen || w.until <= now {
                    out.push((w, seen));
                } else {
                    p.push(w);
                }
            }
            out
        };
        for (w, seen) in ready {
            if seen {
                self.call_now(sh, w.ext, w.ticket, &w.args);
            } else {
                sh.complete(
                    w.ticket,
                    Err(format!(
                        "the server of `{}` is not available: discovery found no reader of its requests within `wait_ms`",
                        w.topic
                    )),
                    &w.topic,
                );
            }
        }
    }

    /// Sends a call's request or an action's goal, now.
    fn call_now(&self, sh: &Shared, ext: ExternId, ticket: Ticket, args: &[Value]) {
        if let Some(i) = self.actions.of_extern(ext) {
            return self.actions.start(self, sh, i, ticket, args.to_vec());
        }
        let Some(c) = self.clients.get(&ext) else {
            return;
        };
        let topic = &c.req.topic;
        let result = c
            .binding
            .request
            .encode(args)
            .map_err(|e| format!("the request to `{topic}` does not encode: {e}"))
            .and_then(|p| self.request(&c.req, p, ticket, Then::Call(ext), c.binding.timeout_ms));
        if let Err(e) = result {
            sh.complete(ticket, Err(e), topic);
        }
    }

    /// Sends `payload` as a request of `req`, whose reply answers `then`
    /// of `ticket` unless `timeout_ms` passes first.
    fn request(
        &self,
        req: &Requester,
        payload: Vec<u8>,
        ticket: Ticket,
        then: Then,
        timeout_ms: u64,
    ) -> Result<(), String> {
        let seq = req.seq.fetch_add(1, Relaxed) as i64;
        {
            let mut w = self.waiting.lock().unwrap_or_else(|e| e.into_inner());
            if w.len() >= MAX_IN_FLIGHT {
                return Err("too many calls in flight".into());
            }
            let deadline = Instant::now() + Duration::from_millis(timeout_ms);
            w.insert(
                (req.id, seq),
                Waiting {
                    ticket,
                    deadline,
                    then,
                },
            );
        }
        req.writer
            .write(Raw(with_header(&payload, req.id, seq)), None)
            .map_err(|e| {
                self.waiting
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .remove(&(req.id, seq));
                format!("the request to `{}` was not sent: {e:?}", req.topic)
            })
    }

    /// A reply (`body`, without the request header) to what `w` waited for.
    fn replied(&self, sh: &Shared, topic: &str, w: Waiting, body: &[u8]) {
        match w.then {
            Then::Call(ext) => {
                let Some(client) = self.clients.get(&ext) else {
                    return;
                };
                let result = client
                    .binding
                    .response
                    .decode(body)
                    .map(|mut v| v.pop().unwrap_or(Value::Int(0)))
                    .map_err(|e| format!("the reply of `{topic}` does not decode: {e}"));
                sh.complete(w.ticket, result, topic);
            }
            then => self.actions.replied(self, sh, w.ticket, then, body),
        }
    }

    /// The VM cancelled, paused or resumed the call of `ticket` to extern
    /// `ext`: for an action, its goal is cancelled, or sent again.
    /// A call waiting for its server is forgotten on `cancel`; a call
    /// with a `control` topic is told there.
    pub(super) fn notify(&self, sh: &Shared, what: &str, ticket: Ticket, ext: ExternId) {
        if what == "cancel" {
            self.pending
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .retain(|p| p.ticket != ticket);
        }
        if self.actions.of_extern(ext).is_some() {
            return self.actions.notify(self, sh, what, ticket);
        }
        let (Some(c), Some(&i)) = (self.clients.get(&ext), self.control_of.get(&ext)) else {
            return;
        };
        let (topic, w) = &self.controls[i];
        let text =
            serde_json::json!({ "ticket": ticket, "action": what, "service": c.binding.service })
                .to_string();
        let sent = self
            .notice
            .encode(&[Value::from(text.as_str())])
            .and_then(|p| w.write(Raw(p), None).map_err(|e| format!("{e:?}")));
        match sent {
            Ok(()) => {
                sh.counters.notices.fetch_add(1, Relaxed);
            }
            Err(e) => sh.problem("notice", topic, e),
        }
    }

    /// Publishes a `log` line on `/rosout` (on the tick thread, as the
    /// zenoh side does).
    pub(super) fn rosout(&self, sh: &Shared, values: &[Value]) {
        let Some((w, codec, topic)) = &self.rosout else {
            return;
        };
        let sent = codec
            .encode(values)
            .and_then(|p| w.write(Raw(p), None).map_err(|e| format!("{e:?}")));
        match sent {
            Ok(()) => {
                sh.counters.published.fetch_add(1, Relaxed);
            }
            Err(e) => {
                sh.counters.publish_failed.fetch_add(1, Relaxed);
                sh.problem("publish", topic, e);
            }
        }
    }

    /// The actions the program serves over DDS.
    pub(super) fn action_servers(&self) -> Arc<Servers> {
        self.action_servers.clone()
    }

    /// A reader of `topic` (binding file `file`, for errors).
    fn reader(&self, file: &str, topic: &str, ty: &str, q: Qos) -> Result<Reader, BridgeError> {
        let err = |what: String| BridgeError(format!("{file}: DDS: {what}"));
        let qos = policies(q);
        let t = self
            .participant
            .create_topic(topic.to_owned(), ty.to_owned(), &qos, TopicKind::NoKey)
            .map_err(|e| err(format!("topic `{topic}`: {e:?}")))?;
        self.subscriber
            .create_datareader_no_key::<Raw, RawAdapter>(&t, Some(qos))
            .map_err(|e| err(format!("reader `{topic}`: {e:?}")))
    }

    /// With `use_sim_time`: `/clock`'s readings go to `on_clock` from now
    /// on (before [`Dds::start`]: the run waits for the first), taken by
    /// a thread of their own.
    ///
    /// # Errors
    /// rustdds refusing the reader, or no thread.
    pub(super) fn follow_clock(
        &self,
        file: &str,
        sh: &Arc<Shared>,
        codec: Codec,
        on_clock: OnClock,
    ) -> Result<(), BridgeError> {
        let ty = codec
            .message()
            .map(|m| dds_name(&m.name))
            .unwrap_or_default();
        let topic = dds_topic("rt", "", "/clock");
        let mut r = self.reader(file, &topic, &ty, super::CLOCK_QOS)?;
        let (sh, stop) = (sh.clone(), self.stop.clone());
        let t = std::thread::Builder::new()
            .name("rpl-dds-clock".into())
            .spawn(move || {
                while !stop.load(Relaxed) {
                    match r.take_next_sample() {
                        Ok(Some(sample)) => {
                            let payload = sample.into_value().0;
                            super::clock_reading(&sh, &topic, &codec, &payload, &*on_clock);
                        }
                        Ok(None) => std::thread::sleep(IDLE_POLL),
                        Err(e) => {
                            sh.counters.bad_messages.fetch_add(1, Relaxed);
                            sh.problem("message", &topic, format!("{e:?}"));
                        }
                    }
                }
            })
            .map_err(|e| BridgeError(format!("{file}: DDS: {e}")))?;
        *self.clock.lock().unwrap_or_else(|e| e.into_inner()) = Some(t);
        Ok(())
    }

    /// Forgets the service calls of `tickets` (cancelled: a late reply is
    /// dropped). An action's cancel is [`Dds::notify`]'s.
    pub(super) fn forget(&self, tickets: &[Ticket]) {
        self.waiting
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|_, v| !(matches!(v.then, Then::Call(_)) && tickets.contains(&v.ticket)));
    }

    /// Publishes a sync extern's message on writer `i` (on the publisher
    /// thread).
    pub(super) fn publish(&self, sh: &Shared, i: usize, payload: Vec<u8>) {
        let (topic, w) = &self.writers[i];
        match w.write(Raw(payload), None) {
            Ok(()) => {
                sh.counters.published.fetch_add(1, Relaxed);
            }
            Err(e) => {
                sh.counters.publish_failed.fetch_add(1, Relaxed);
                sh.problem("publish", topic, format!("{e:?}"));
            }
        }
    }

    /// The program's answer to served request `id` (on the publisher thread).
    pub(super) fn answer(
        &self,
        sh: &Shared,
        name: &str,
        id: i64,
        payload: Result<Vec<u8>, String>,
    ) {
        let w = u64::try_from(id).ok().and_then(|id| {
            self.served
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .remove(&id)
        });
        let Some((i, cid, seq, _)) = w else {
            sh.counters.answers_unknown.fetch_add(1, Relaxed);
            return sh.problem("reply", name, format!("request {id} is not waiting"));
        };
        let (topic, writer) = &self.servers[i];
        match payload {
            Ok(p) => match writer.write(Raw(with_header(&p, cid, seq)), None) {
                Ok(()) => {
                    sh.counters.answered.fetch_add(1, Relaxed);
                }
                Err(e) => {
                    sh.counters.requests_failed.fetch_add(1, Relaxed);
                    sh.problem("reply", topic, format!("{e:?}"));
                }
            },
            Err(e) => {
                sh.counters.requests_failed.fetch_add(1, Relaxed);
                sh.problem("reply", topic, format!("the answer does not encode: {e}"));
            }
        }
    }

    /// Checks each endpoint discovery found on one of our topics since the
    /// last check: Jazzy's rmw puts `typehash=RIHS01_…;` in its USER_DATA,
    /// and a hash that differs from our type's means the two sides were
    /// built from different definitions of the same type name (DDS itself
    /// matches them by name only). Reported once per endpoint, as a
    /// `type` problem; an endpoint without the hash (before Jazzy, or not
    /// ROS) is not judged.
    fn check_types(&self, sh: &Shared) {
        let me = self.participant.guid().prefix;
        let found = self
            .participant
            .discovered_writers()
            .into_iter()
            .map(|w| {
                (
                    w.writer_proxy.remote_writer_guid,
                    w.publication_topic_data.topic_name,
                    w.user_data,
                    "publisher",
                )
            })
            .chain(self.participant.discovered_readers().into_iter().map(|r| {
                (
                    r.reader_proxy.remote_reader_guid,
                    r.subscription_topic_data.topic_name().clone(),
                    r.user_data,
                    "subscriber",
                )
            }));
        let mut checked = self.checked.lock().unwrap_or_else(|e| e.into_inner());
        for (guid, topic, user_data, kind) in found {
            if guid.prefix == me || checked.contains(&guid) {
                continue;
            }
            let Some((ty, ours)) = self.hashes.get(&topic) else {
                continue;
            };
            checked.insert(guid);
            if let Some(theirs) = user_data_hash(&user_data) {
                if theirs != *ours {
                    sh.problem(
                        "type",
                        &topic,
                        format!("a peer's {kind} of `{ty}` has type hash {theirs}, this side's is {ours}: the two definitions differ"),
                    );
                }
            }
        }
    }

    /// How many other participants discovery has found.
    pub(super) fn reached(&self) -> usize {
        self.participant
            .discovered_writers()
            .iter()
            .map(|w| w.writer_proxy.remote_writer_guid.prefix)
            .chain(
                self.participant
                    .discovered_readers()
                    .iter()
                    .map(|r| r.reader_proxy.remote_reader_guid.prefix),
            )
            .filter(|p| *p != self.participant.guid().prefix)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    }

    /// The participant's GUID prefix, for the start line.
    pub(super) fn id(&self) -> String {
        format!("{:?}", self.participant.guid().prefix)
    }

    /// Stops taking samples.
    pub(super) fn stop(&self) {
        self.stop.store(true, Relaxed);
        for t in [&self.thread, &self.clock] {
            if let Some(t) = t.lock().unwrap_or_else(|e| e.into_inner()).take() {
                let _ = t.join();
            }
        }
    }
}

/// Each topic of `binding` (`rt/…`) with its type's name and RIHS01 hash.
fn topic_hashes(binding: &Binding) -> BTreeMap<String, (String, String)> {
    let s = &binding.session;
    let codecs = binding
        .sensors
        .iter()
        .map(|x| (&x.topic, &x.codec))
        .chain(binding.events.iter().map(|x| (&x.topic, &x.codec)))
        .chain(binding.publishes.iter().map(|x| (&x.topic, &x.codec)));
    codecs
        .filter_map(|(topic, codec)| {
            let m = codec.message()?;
            Some((
                dds_topic("rt", &s.namespace, topic),
                (m.name.clone(), crate::rihs::message_hash(m).to_owned()),
            ))
        })
        .collect()
}

/// The `typehash=` value of an endpoint's USER_DATA (`key=value;` pairs,
/// as rmw_dds_common writes them), if it has one.
fn user_data_hash(user_data: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(user_data);
    let at = text.find("typehash=")? + "typehash=".len();
    let rest = &text[at..];
    let end = rest.find([';', '\0']).unwrap_or(rest.len());
    Some(rest[..end].to_owned())
}

/// rmw_cyclonedds's request header before the message: the client's id
/// (8 bytes) and the sequence number (int64), after the encapsulation
/// header; 16 bytes, so the message's alignment is unchanged.
fn with_header(payload: &[u8], id: u64, seq: i64) -> Vec<u8> {
    let mut v = Vec::with_capacity(payload.len() + 16);
    v.extend_from_slice(payload.get(..4).unwrap_or(&[0, 1, 0, 0]));
    v.extend(id.to_le_bytes());
    v.extend(seq.to_le_bytes());
    v.extend_from_slice(payload.get(4..).unwrap_or_default());
    v
}

/// The (client id, sequence, payload without them) of a request or reply.
fn split_header(payload: &[u8]) -> Option<(u64, i64, Vec<u8>)> {
    let le = payload.get(1) == Some(&1);
    let id: [u8; 8] = payload.get(4..12)?.try_into().ok()?;
    let seq: [u8; 8] = payload.get(12..20)?.try_into().ok()?;
    let (id, seq) = if le {
        (u64::from_le_bytes(id), i64::from_le_bytes(seq))
    } else {
        (u64::from_be_bytes(id), i64::from_be_bytes(seq))
    };
    let mut rest = payload[..4].to_vec();
    rest.extend_from_slice(&payload[20..]);
    Some((id, seq, rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_request_header_goes_between_the_encapsulation_and_the_message() {
        let p = [0, 1, 0, 0, 7, 8];
        let h = with_header(&p, 0x0102, -3);
        assert_eq!(h.len(), 22);
        assert_eq!(split_header(&h), Some((0x0102, -3, p.to_vec())));
        assert_eq!(split_header(&h[..10]), None);
        assert_eq!(dds_topic("rt", "/r1", "battery"), "rt/r1/battery");
        assert_eq!(dds_topic("rq", "", "/dock"), "rq/dock");
        assert_eq!(
            srv_part("std_srvs/srv/Trigger", "Request"),
            "std_srvs::srv::dds_::Trigger_Request_"
        );
    }

    #[test]
    fn the_type_hash_is_read_from_user_data_as_rmw_writes_it() {
        // A CDR octet sequence: its length, then the text.
        let mut ud = 27u32.to_le_bytes().to_vec();
        ud.extend(b"typehash=RIHS01_ab12;x=y;\0\0");
        assert_eq!(user_data_hash(&ud).as_deref(), Some("RIHS01_ab12"));
        assert_eq!(
            user_data_hash(b"typehash=RIHS01_cd"),
            Some("RIHS01_cd".into())
        );
        assert_eq!(user_data_hash(b"other=1;"), None);
        assert_eq!(user_data_hash(&[0xff, 0xfe]), None);
    }
}
