//! Actions the program serves (`[actions.NAME]`), as rcl_action's server
//! works over rmw_zenoh: queryables for `<action>/_action/send_goal`,
//! `cancel_goal` and `get_result`, publishers for `feedback` and `status`
//! (reliable, transient local, depth 1). Each accepted goal is an
//! occurrence of `@NAME(id, …)`; the program's feedback extern publishes
//! feedback and its result extern ends the goal, answering every waiting
//! `get_result`. A client's cancel marks the goal canceling and raises the
//! cancel event; the program's result then ends it canceled.

use super::{attachment, attachment_of, Endpoint, Graph, Shared};
use crate::binding::{ActionServerBinding, Binding};
use crate::codec::Codec;
use crate::iface::{dds_name, Store};
use crate::keys::{self, Entity};
use crate::plan::Plan;
use crate::qos::Qos;
use crate::rihs;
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

/// One served action's endpoints.
pub(super) struct Server {
    pub(super) binding: ActionServerBinding,
    pub(super) keys: [String; 3],
    feedback: (zenoh_ext::AdvancedPublisher<'static>, Endpoint),
    status: (zenoh_ext::AdvancedPublisher<'static>, Endpoint),
    /// GetResult's response with every field its default: status 0
    /// (unknown), an empty result.
    empty_result: Codec,
}

struct Goal {
    server: usize,
    uuid: [u8; 16],
    status: i8,
    /// The GetResult response, once the program ended the goal.
    result: Option<Vec<u8>>,
    /// `get_result` queries waiting for it, with their attachments' seq
    /// and gid.
    waiting: Vec<(zenoh::query::Query, i64, [u8; 16])>,
}

/// The served actions and their goals.
pub(super) struct Servers {
    pub(super) list: Vec<Server>,
    goals: Mutex<BTreeMap<u64, Goal>>,
    next_id: AtomicU64,
    ros: bool,
}

impl Servers {
    pub(super) fn open(
        session: &zenoh::Session,
        binding: &Binding,
        graph: &mut Graph,
    ) -> Result<Servers, super::BridgeError> {
        let s = &binding.session;
        let err = |e: String| super::BridgeError(format!("{}: {e}", binding.file));
        let mut store = Store::new(Vec::new());
        let cancel = store
            .service("action_msgs/srv/CancelGoal")
            .map_err(|e| err(e.to_string()))?;
        let status = store
            .message("action_msgs/msg/GoalStatusArray")
            .map_err(|e| err(e.to_string()))?;
        let mut list = Vec::new();
        for ab in &binding.action_servers {
            let t = &ab.ty;
            let base = keys::qualify(&s.namespace, &ab.action);
            let name = |leaf: &str| format!("{base}/_action/{leaf}");
            let mut server = |leaf: &str, srv: &crate::iface::SrvType| {
                let n = name(leaf);
                graph.declare(
                    session,
                    binding,
                    Entity::Server,
                    Some((
                        &n,
                        &dds_name(&srv.name),
                        rihs::service_hash(srv),
                        Qos::DEFAULT,
                    )),
                )?;
                Ok::<_, super::BridgeError>(keys::service_key(s, &n, Some(srv)))
            };
            let keys = [
                server("send_goal", &t.send_goal)?,
                server("cancel_goal", &cancel)?,
                server("get_result", &t.get_result)?,
            ];
            let mut publisher = |leaf: &str, m: &crate::iface::MsgType, qos: Qos| {
                let n = name(leaf);
                let gid = graph.declare(
                    session,
                    binding,
                    Entity::Publisher,
                    Some((&n, &dds_name(&m.name), rihs::message_hash(m), qos)),
                )?;
                let key = keys::topic_key(s, &n, Some(m));
                let p = super::advanced_publisher(session, key.clone(), qos)
                    .wait()
                    .map_err(|e| err(format!("cannot declare publisher `{key}`: {e}")))?;
                Ok::<_, super::BridgeError>((p, Endpoint::new(gid)))
            };
            let feedback = publisher("feedback", &t.feedback_message, Qos::DEFAULT)?;
            let status = publisher(
                "status",
                &status,
                Qos {
                    reliable: true,
                    transient_local: true,
                    depth: Some(1),
                },
            )?;
            let empty = Plan::new(&t.get_result.response, &[], &[]).map_err(err)?;
            list.push(Server {
                binding: ab.clone(),
                keys,
                feedback,
                status,
                empty_result: Codec::Cdr(Arc::new(empty)),
            });
        }
        Ok(Servers {
            list,
            goals: Mutex::new(BTreeMap::new()),
            next_id: AtomicU64::new(1),
            ros: s.protocol == crate::binding::Protocol::Ros2,
        })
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
            let _ = q.reply_err("a request shorter than its goal id").wait();
            return;
        };
        sh.counters.requests.fetch_add(1, Relaxed);
        match which {
            0 => self.send_goal(sh, i, q, &payload, uuid, seq, gid),
            1 => self.cancel_goal(sh, i, q, uuid, seq, gid),
            _ => self.get_result(sh, i, q, uuid, seq, gid),
        }
    }

    fn reply(&self, q: &zenoh::query::Query, payload: Vec<u8>, seq: i64, gid: &[u8; 16]) -> bool {
        let mut r = q.reply(q.key_expr().clone(), payload);
        if self.ros {
            r = r.attachment(attachment(seq, gid));
        }
        r.wait().is_ok()
    }

    #[allow(clippy::too_many_arguments)]
    fn send_goal(
        &self,
        sh: &Shared,
        i: usize,
        q: zenoh::query::Query,
        payload: &[u8],
        uuid: [u8; 16],
        seq: i64,
        gid: [u8; 16],
    ) {
        let s = &self.list[i];
        let label = &s.keys[0];
        // SendGoal's response: `bool accepted`, then a stamp (zero: the
        // goal's time is the program's, not the wall's).
        let response = |accepted: bool| {
            let mut p = vec![0, 1, 0, 0, u8::from(accepted), 0, 0, 0];
            p.extend([0u8; 8]);
            p
        };
        let values = match s.binding.goal.decode(payload) {
            Ok(v) => v,
            Err(e) => {
                sh.counters.requests_failed.fetch_add(1, Relaxed);
                sh.problem("request", label, format!("the goal does not decode: {e}"));
                self.reply(&q, response(false), seq, &gid);
                return;
            }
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
            sh.counters.requests_failed.fetch_add(1, Relaxed);
            sh.problem(
                "request",
                label,
                format!("goal rejected: {MAX_ACTIVE} goals are active already, or its id is taken"),
            );
            self.reply(&q, response(false), seq, &gid);
            return;
        };
        let mut args = Vec::with_capacity(values.len() + 1);
        args.push(Value::Int(id as i64));
        args.extend(values);
        if let Err(why) = sh.try_send(Input::Event(s.binding.event, args)) {
            self.lock().remove(&id);
            sh.counters.requests_failed.fetch_add(1, Relaxed);
            sh.problem(
                "request",
                label,
                format!("goal rejected: the program cannot take it: {why}"),
            );
            self.reply(&q, response(false), seq, &gid);
            return;
        }
        self.reply(&q, response(true), seq, &gid);
        sh.counters.answered.fetch_add(1, Relaxed);
        sh.note_served(&s.binding.action, id, "accepted");
        self.publish_status(sh, i);
    }

    fn cancel_goal(
        &self,
        sh: &Shared,
        i: usize,
        q: zenoh::query::Query,
        uuid: [u8; 16],
        seq: i64,
        gid: [u8; 16],
    ) {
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
        self.reply(&q, p, seq, &gid);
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

    fn get_result(
        &self,
        sh: &Shared,
        i: usize,
        q: zenoh::query::Query,
        uuid: [u8; 16],
        seq: i64,
        gid: [u8; 16],
    ) {
        let mut goals = self.lock();
        let Some(g) = goals.values_mut().find(|g| g.server == i && g.uuid == uuid) else {
            drop(goals);
            // rcl_action answers an unknown goal with STATUS_UNKNOWN and an
            // empty result: status 0, then the Result's zeros.
            let empty = self.list[i].empty_result.encode(&[]).unwrap_or_default();
            self.reply(&q, empty, seq, &gid);
            sh.counters.answered.fetch_add(1, Relaxed);
            return;
        };
        match &g.result {
            Some(r) => {
                let r = r.clone();
                drop(goals);
                self.reply(&q, r, seq, &gid);
                sh.counters.answered.fetch_add(1, Relaxed);
            }
            None if g.waiting.len() < MAX_WAITERS => g.waiting.push((q, seq, gid)),
            None => {
                drop(goals);
                sh.counters.requests_failed.fetch_add(1, Relaxed);
                sh.problem(
                    "request",
                    &self.list[i].keys[2],
                    format!("{MAX_WAITERS} get_result requests wait for this goal already"),
                );
                let _ = q
                    .reply_err("too many get_result requests for this goal")
                    .wait();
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
                let mut put = s.feedback.0.put(p);
                if let Some(a) = s.feedback.1.next(self.ros) {
                    put = put.attachment(a);
                }
                match put.wait() {
                    Ok(()) => {
                        sh.counters.published.fetch_add(1, Relaxed);
                    }
                    Err(e) => {
                        sh.counters.publish_failed.fetch_add(1, Relaxed);
                        sh.problem("publish", &s.binding.action, e.to_string());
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
        for (q, seq, gid) in waiting {
            if self.reply(&q, payload.clone(), seq, &gid) {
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
        let mut put = s.status.0.put(p);
        if let Some(a) = s.status.1.next(self.ros) {
            put = put.attachment(a);
        }
        if let Err(e) = put.wait() {
            sh.counters.publish_failed.fetch_add(1, Relaxed);
            sh.problem("publish", &s.binding.action, e.to_string());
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
