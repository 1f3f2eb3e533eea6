//! Actions the program serves (`[actions.NAME]`), as rcl_action's server
//! works over rmw_zenoh: queryables for `<action>/_action/send_goal`,
//! `cancel_goal` and `get_result`, publishers for `feedback` and `status`
//! (reliable, transient local, depth 1). Each accepted goal is an
//! occurrence of `@NAME(id, …)`; the program's feedback extern publishes
//! feedback and its result extern ends the goal, answering every waiting
//! `get_result`. A client's cancel marks the goal canceling and raises the
//! cancel event; the program's result then ends it canceled.
//!
//! The goal book here is the wire's business of neither transport: a
//! [`ServerWire`] carries the replies and publications, rmw_zenoh's
//! queryables and publishers ([`Servers::open`]) or DDS's writers
//! (`dds/serve_action.rs`).

use super::{attachment, attachment_of, Endpoint, Graph, Shared};
use crate::binding::{ActionServerBinding, Binding};
use crate::codec::Codec;
use crate::keys::{self, Entity};
use crate::plan::Plan;
use crate::qos::Qos;
use rpl_bytecode::Value;
use rpl_vm::Input;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use zenoh::Wait;

/// Goals not yet ended, at most, across the served actions: one more is
/// rejected. Ended goals are kept for late `get_result`s up to
/// [`MAX_ENDED`], the oldest forgotten first.
pub const MAX_ACTIVE: usize = 1024;
/// Ended goals kept for their results.
pub const MAX_ENDED: usize = 256;
/// `get_result` queries held for one goal, at most.
const MAX_WAITERS: usize = 64;

const ACCEPTED: i8 = 1;
const EXECUTING: i8 = 2;
const CANCELING: i8 = 3;
const SUCCEEDED: i8 = 4;
const CANCELED: i8 = 5;
const ABORTED: i8 = 6;

/// One served action: its binding, the labels of its three services (for
/// problems) and the empty GetResult response.
pub(super) struct Server {
    pub(super) binding: ActionServerBinding,
    pub(super) keys: [String; 3],
    /// GetResult's response with every field its default: status 0
    /// (unknown), an empty result.
    empty_result: Codec,
}

impl Server {
    /// Server `binding`, its services labelled `keys`.
    pub(super) fn new(binding: &ActionServerBinding, keys: [String; 3]) -> Result<Server, String> {
        let empty = Plan::new(&binding.ty.get_result.response, &[], &[])?;
        Ok(Server {
            binding: binding.clone(),
            keys,
            empty_result: Codec::Cdr(Arc::new(empty)),
        })
    }
}

/// Who asked, to reply to them.
pub(super) enum Asker {
    /// A zenoh query, with its attachment's sequence number and gid.
    Zenoh(zenoh::query::Query, i64, [u8; 16]),
    /// rmw_cyclonedds's request header: the client's id and sequence.
    #[cfg_attr(not(feature = "dds"), allow(dead_code))]
    Dds(u64, i64),
}

/// The wire under the served actions.
pub(super) trait ServerWire: Send + Sync {
    /// Sends `payload` as the reply to `asker` on service `which` (0
    /// send_goal, 1 cancel_goal, 2 get_result) of server `i`; whether it
    /// went.
    fn reply(&self, i: usize, which: usize, asker: &Asker, payload: Vec<u8>) -> bool;
    /// Refuses `asker`'s request with `why`, where the wire has error
    /// replies (zenoh); over DDS the client times out.
    fn refuse(&self, asker: &Asker, why: &str);
    /// Publishes on server `i`'s feedback topic, or with `status` its
    /// status topic.
    fn publish(&self, i: usize, status: bool, payload: Vec<u8>) -> Result<(), String>;
}

/// rmw_zenoh's wire: replies to queries, with the rmw attachment in ROS 2
/// mode, and each server's feedback and status publishers.
struct ZenohWire {
    ros: bool,
    publishers: Vec<[(zenoh_ext::AdvancedPublisher<'static>, Endpoint); 2]>,
}

impl ServerWire for ZenohWire {
    fn reply(&self, _: usize, _: usize, asker: &Asker, payload: Vec<u8>) -> bool {
        let Asker::Zenoh(q, seq, gid) = asker else {
            return false;
        };
        let mut r = q.reply(q.key_expr().clone(), payload);
        if self.ros {
            r = r.attachment(attachment(*seq, gid));
        }
        r.wait().is_ok()
    }

    fn refuse(&self, asker: &Asker, why: &str) {
        if let Asker::Zenoh(q, _, _) = asker {
            let _ = q.reply_err(why.to_owned()).wait();
        }
    }

    fn publish(&self, i: usize, status: bool, payload: Vec<u8>) -> Result<(), String> {
        let (p, endpoint) = &self.publishers[i][usize::from(status)];
        let mut put = p.put(payload);
        if let Some(a) = endpoint.next(self.ros) {
            put = put.attachment(a);
        }
        put.wait().map_err(|e| e.to_string())
    }
}

struct Goal {
    server: usize,
    uuid: [u8; 16],
    status: i8,
    /// The GetResult response, once the program ended the goal.
    result: Option<Vec<u8>>,
    /// `get_result` requests waiting for it.
    waiting: Vec<Asker>,
}

/// The served actions and their goals.
pub(super) struct Servers {
    pub(super) list: Vec<Server>,
    goals: Mutex<BTreeMap<u64, Goal>>,
    next_id: AtomicU64,
    wire: Box<dyn ServerWire>,
}

impl Servers {
    pub(super) fn open(
        session: &zenoh::Session,
        binding: &Binding,
        graph: &mut Graph,
    ) -> Result<Servers, super::BridgeError> {
        let s = &binding.session;
        let err = |e: String| super::BridgeError(format!("{}: {e}", binding.file));
        let (cancel, status) = super::action::fixed_types().map_err(err)?;
        let mut list = Vec::new();
        let mut publishers = Vec::new();
        for ab in &binding.action_servers {
            let t = &ab.ty;
            let base = keys::qualify(&s.namespace, &ab.action);
            let name = |leaf: &str| format!("{base}/_action/{leaf}");
            let mut server = |leaf: &str, srv: &crate::iface::SrvType| {
                let n = name(leaf);
                graph.service(session, binding, Entity::Server, &n, srv)?;
                Ok::<_, super::BridgeError>(keys::service_key(s, &n, Some(srv)))
            };
            let keys = [
                server("send_goal", &t.send_goal)?,
                server("cancel_goal", &cancel)?,
                server("get_result", &t.get_result)?,
            ];
            let mut publisher = |leaf: &str, m: &crate::iface::MsgType, qos: Qos| {
                let n = name(leaf);
                let gid = graph.topic(session, binding, Entity::Publisher, &n, m, qos)?;
                let key = keys::topic_key(s, &n, Some(m));
                let p = super::advanced_publisher(session, key.clone(), qos)
                    .wait()
                    .map_err(|e| err(format!("cannot declare publisher `{key}`: {e}")))?;
                Ok::<_, super::BridgeError>((p, Endpoint::new(gid)))
            };
            publishers.push([
                publisher("feedback", &t.feedback_message, Qos::DEFAULT)?,
                publisher("status", &status, super::action::STATUS_QOS)?,
            ]);
            list.push(Server::new(ab, keys).map_err(err)?);
        }
        let ros = s.protocol == crate::binding::Protocol::Ros2;
        Ok(Servers::new(list, Box::new(ZenohWire { ros, publishers })))
    }

    /// The servers of `list` over `wire`.
    pub(super) fn new(list: Vec<Server>, wire: Box<dyn ServerWire>) -> Servers {
        Servers {
            list,
            goals: Mutex::new(BTreeMap::new()),
            next_id: AtomicU64::new(1),
            wire,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<u64, Goal>> {
        self.goals.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A query on one of server `i`'s three services (`which`: 0
    /// send_goal, 1 cancel_goal, 2 get_result).
    pub(super) fn query(&self, sh: &Shared, i: usize, which: usize, q: zenoh::query::Query) {
        let (seq, gid) = q
            .attachment()
            .and_then(attachment_of)
            .map_or((0, [0; 16]), |(seq, _, gid)| (seq, gid));
        let payload = q
            .payload()
            .map(|p| p.to_bytes().to_vec())
            .unwrap_or_default();
        self.request(sh, i, which, &payload, Asker::Zenoh(q, seq, gid));
    }

    /// A request (`payload`, CDR) on service `which` of server `i`.
    pub(super) fn request(
        &self,
        sh: &Shared,
        i: usize,
        which: usize,
        payload: &[u8],
        asker: Asker,
    ) {
        let Some(uuid) = payload
            .get(4..20)
            .and_then(|u| <[u8; 16]>::try_from(u).ok())
        else {
            sh.counters.requests_failed.fetch_add(1, Relaxed);
            sh.problem(
                "request",
                &self.list[i].keys[which],
                "shorter than a goal id".into(),
            );
            self.wire
                .refuse(&asker, "a request shorter than its goal id");
            return;
        };
        sh.counters.requests.fetch_add(1, Relaxed);
        match which {
            0 => self.send_goal(sh, i, &asker, payload, uuid),
            1 => self.cancel_goal(sh, i, &asker, uuid),
            _ => self.get_result(sh, i, asker, uuid),
        }
    }

    fn send_goal(&self, sh: &Shared, i: usize, asker: &Asker, payload: &[u8], uuid: [u8; 16]) {
        let s = &self.list[i];
        let label = &s.keys[0];
        // SendGoal's response: `bool accepted`, then a stamp (zero: the
        // goal's time is the program's, not the wall's).
        let response = |accepted: bool| {
            let mut p = vec![0, 1, 0, 0, u8::from(accepted), 0, 0, 0];
            p.extend([0u8; 8]);
            p
        };
        // A goal refused: counted, traced with `why`, and answered so.
        let reject = |why: String| {
            sh.counters.requests_failed.fetch_add(1, Relaxed);
            sh.problem("request", label, why);
            self.wire.reply(i, 0, asker, response(false));
        };
        let values = match s.binding.goal.decode(payload) {
            Ok(v) => v,
            Err(e) => return reject(format!("the goal does not decode: {e}")),
        };
        let id = {
            let mut goals = self.lock();
            let active = goals.values().filter(|g| g.result.is_none()).count();
            if active >= MAX_ACTIVE || goals.values().any(|g| g.server == i && g.uuid == uuid) {
                None
            } else {
                let id = self.next_id.fetch_add(1, Relaxed);
                goals.insert(
                    id,
                    Goal {
                        server: i,
                        uuid,
                        status: ACCEPTED,
                        result: None,
                        waiting: Vec::new(),
                    },
                );
                Some(id)
            }
        };
        let Some(id) = id else {
            return reject(format!(
                "goal rejected: {MAX_ACTIVE} goals are active already, or its id is taken"
            ));
        };
        let mut args = Vec::with_capacity(values.len() + 1);
        args.push(Value::Int(id as i64));
        args.extend(values);
        if let Err(why) = sh.try_send(Input::Event(s.binding.event, args)) {
            self.lock().remove(&id);
            return reject(format!("goal rejected: the program cannot take it: {why}"));
        }
        self.wire.reply(i, 0, asker, response(true));
        sh.counters.answered.fetch_add(1, Relaxed);
        sh.note_served(&s.binding.action, id, "accepted");
        self.publish_status(sh, i);
    }

    fn cancel_goal(&self, sh: &Shared, i: usize, asker: &Asker, uuid: [u8; 16]) {
        let s = &self.list[i];
        // An all-zero id cancels every goal (rcl_action's rule, without the
        // stamp's refinement: all of them).
        let all = uuid == [0; 16];
        let (code, canceling) = {
            let mut goals = self.lock();
            let mut hit = Vec::new();
            let mut terminated = false;
            for (id, g) in goals.iter_mut() {
                if g.server != i || !(all || g.uuid == uuid) {
                    continue;
                }
                if g.result.is_some() {
                    terminated = true;
                } else {
                    g.status = CANCELING;
                    hit.push((*id, g.uuid));
                }
            }
            let code: u8 = match (hit.is_empty(), terminated) {
                (false, _) => 0,
                (true, true) => 3,
                (true, false) => 2,
            };
            (code, hit)
        };
        // CancelGoal's response: `int8 return_code`, then the goals
        // canceling as GoalInfo (id, zero stamp).
        let mut p = vec![0, 1, 0, 0, code, 0, 0, 0];
        p.extend((canceling.len() as u32).to_le_bytes());
        for (_, u) in &canceling {
            p.extend(u);
            p.extend([0u8; 8]);
        }
        self.wire.reply(i, 1, asker, p);
        sh.counters.answered.fetch_add(1, Relaxed);
        for (id, _) in &canceling {
            sh.note_served(&s.binding.action, *id, "canceling");
            if let Some(e) = s.binding.cancel {
                sh.send(Input::Event(e, vec![Value::Int(*id as i64)]), &s.keys[1]);
            }
        }
        if !canceling.is_empty() {
            self.publish_status(sh, i);
        }
    }

    fn get_result(&self, sh: &Shared, i: usize, asker: Asker, uuid: [u8; 16]) {
        let mut goals = self.lock();
        let Some(g) = goals.values_mut().find(|g| g.server == i && g.uuid == uuid) else {
            drop(goals);
            // rcl_action answers an unknown goal with STATUS_UNKNOWN and an
            // empty result: status 0, then the Result's zeros.
            let empty = self.list[i].empty_result.encode(&[]).unwrap_or_default();
            self.wire.reply(i, 2, &asker, empty);
            sh.counters.answered.fetch_add(1, Relaxed);
            return;
        };
        match &g.result {
            Some(r) => {
                let r = r.clone();
                drop(goals);
                self.wire.reply(i, 2, &asker, r);
                sh.counters.answered.fetch_add(1, Relaxed);
            }
            None if g.waiting.len() < MAX_WAITERS => g.waiting.push(asker),
            None => {
                drop(goals);
                sh.counters.requests_failed.fetch_add(1, Relaxed);
                sh.problem(
                    "request",
                    &self.list[i].keys[2],
                    format!("{MAX_WAITERS} get_result requests wait for this goal already"),
                );
                self.wire
                    .refuse(&asker, "too many get_result requests for this goal");
            }
        }
    }

    /// The program's feedback for goal `id` (on the publisher thread).
    pub(super) fn feedback(
        &self,
        sh: &Shared,
        i: usize,
        id: i64,
        payload: Result<Vec<u8>, String>,
    ) {
        let s = &self.list[i];
        let uuid = {
            let mut goals = self.lock();
            match u64::try_from(id).ok().and_then(|id| goals.get_mut(&id)) {
                Some(g) if g.server == i && g.result.is_none() => {
                    let first = g.status == ACCEPTED;
                    if first {
                        g.status = EXECUTING;
                    }
                    Some((g.uuid, first))
                }
                _ => None,
            }
        };
        let Some((uuid, first)) = uuid else {
            sh.counters.answers_unknown.fetch_add(1, Relaxed);
            return sh.problem(
                "publish",
                &s.binding.action,
                format!("feedback for goal {id}, which is not active"),
            );
        };
        match payload {
            Ok(mut p) => {
                if p.len() >= 20 {
                    p[4..20].copy_from_slice(&uuid);
                }
                match self.wire.publish(i, false, p) {
                    Ok(()) => {
                        sh.counters.published.fetch_add(1, Relaxed);
                    }
                    Err(e) => {
                        sh.counters.publish_failed.fetch_add(1, Relaxed);
                        sh.problem("publish", &s.binding.action, e);
                    }
                }
            }
            Err(e) => {
                sh.counters.publish_failed.fetch_add(1, Relaxed);
                sh.problem(
                    "publish",
                    &s.binding.action,
                    format!("the feedback does not encode: {e}"),
                );
            }
        }
        if first {
            sh.note_served(&s.binding.action, id as u64, "executing");
            self.publish_status(sh, i);
        }
    }

    /// The program ends goal `id` (on the publisher thread): `succeeded`,
    /// and the GetResult response with a placeholder status.
    pub(super) fn result(
        &self,
        sh: &Shared,
        i: usize,
        id: i64,
        succeeded: bool,
        payload: Result<Vec<u8>, String>,
    ) {
        let s = &self.list[i];
        let mut payload = match payload {
            Ok(p) => p,
            Err(e) => {
                sh.counters.publish_failed.fetch_add(1, Relaxed);
                return sh.problem(
                    "publish",
                    &s.binding.action,
                    format!("the result does not encode: {e}"),
                );
            }
        };
        let (status, waiting) = {
            let mut goals = self.lock();
            let Some(g) = u64::try_from(id)
                .ok()
                .and_then(|id| goals.get_mut(&id))
                .filter(|g| g.server == i && g.result.is_none())
            else {
                drop(goals);
                sh.counters.answers_unknown.fetch_add(1, Relaxed);
                return sh.problem(
                    "publish",
                    &s.binding.action,
                    format!("a result for goal {id}, which is not active"),
                );
            };
            let status = match (g.status, succeeded) {
                (CANCELING, _) => CANCELED,
                (_, true) => SUCCEEDED,
                (_, false) => ABORTED,
            };
            g.status = status;
            if let Some(b) = payload.get_mut(4) {
                *b = status as u8;
            }
            g.result = Some(payload.clone());
            let waiting = std::mem::take(&mut g.waiting);
            // Keep the newest ended goals only.
            let ended: Vec<u64> = goals
                .iter()
                .filter(|(_, g)| g.result.is_some())
                .map(|(id, _)| *id)
                .collect();
            for old in ended.iter().take(ended.len().saturating_sub(MAX_ENDED)) {
                goals.remove(old);
            }
            (status, waiting)
        };
        for asker in waiting {
            if self.wire.reply(i, 2, &asker, payload.clone()) {
                sh.counters.answered.fetch_add(1, Relaxed);
            }
        }
        let name = match status {
            SUCCEEDED => "succeeded",
            CANCELED => "canceled",
            _ => "aborted",
        };
        sh.note_served(&s.binding.action, id as u64, name);
        self.publish_status(sh, i);
    }

    /// Publishes server `i`'s goals as a `GoalStatusArray`: per goal its id,
    /// a zero stamp and its status.
    fn publish_status(&self, sh: &Shared, i: usize) {
        let s = &self.list[i];
        let mut p = vec![0, 1, 0, 0];
        {
            let goals = self.lock();
            let mine: Vec<&Goal> = goals.values().filter(|g| g.server == i).collect();
            p.extend((mine.len() as u32).to_le_bytes());
            for g in mine {
                // GoalStatus: GoalInfo { uuid[16], stamp { int32, uint32 } },
                // int8: the id is bytes (no alignment), the stamp aligns to 4.
                p.extend(g.uuid);
                while (p.len() - 4) % 4 != 0 {
                    p.push(0);
                }
                p.extend([0u8; 8]);
                p.push(g.status as u8);
            }
        }
        if let Err(e) = self.wire.publish(i, true, p) {
            sh.counters.publish_failed.fetch_add(1, Relaxed);
            sh.problem("publish", &s.binding.action, e);
        }
    }

    /// Ends every active goal aborted: the run stops.
    pub(super) fn abort_all(&self, sh: &Shared) {
        let active: Vec<(u64, usize)> = self
            .lock()
            .iter()
            .filter(|(_, g)| g.result.is_none())
            .map(|(id, g)| (*id, g.server))
            .collect();
        for (id, i) in active {
            let r = self.list[i].empty_result.encode(&[]);
            sh.problem(
                "request",
                &self.list[i].binding.action,
                format!("goal {id} aborted: the run stopped"),
            );
            self.result(sh, i, id as i64, false, r);
        }
    }
}
