//! Async externs bound to ROS 2 actions, as rcl_action builds them on
//! rmw_zenoh: three services (`<action>/_action/send_goal`, `cancel_goal`,
//! `get_result`) and two topics (`feedback`, `status`), each an ordinary
//! rmw endpoint with its own token. A call sends a goal with a fresh
//! goal id; once accepted it asks for the result, which completes the
//! call. Feedback for the goal raises the binding's event; the status
//! topic's changes for it are traced. The VM's rules for a call in flight
//! map onto the goal: a quit or fault cancels it; a pause (its behaviour
//! suspended or preempted) cancels it too, since a ROS action cannot be
//! paused, and the resume sends the same goal again under a new id.

use super::{Endpoint, Graph, Job, Shared, NO_SERVER_MARGIN, WAIT_RETRY};
use crate::binding::{ActionBinding, Binding};
use crate::codec::Codec;
use crate::iface::{MsgType, SrvType, Store};
use crate::keys::{self, Entity};
use crate::plan::Plan;
use crate::qos::Qos;
use crossbeam_channel::Sender;
use rpl_bytecode::ids::ExternId;
use rpl_bytecode::{Type, Value};
use rpl_vm::{Input, Ticket};
use std::collections::BTreeMap;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// `action_msgs/msg/GoalStatus` values, by name, for the trace.
const STATUS: [&str; 7] = [
    "unknown",
    "accepted",
    "executing",
    "canceling",
    "succeeded",
    "canceled",
    "aborted",
];
const SUCCEEDED: i64 = 4;

/// rcl_action's status topic profile: reliable, transient local, depth 1.
pub(super) const STATUS_QOS: Qos = Qos {
    reliable: true,
    transient_local: true,
    depth: Some(1),
};

/// The types every action shares: `action_msgs/srv/CancelGoal` and
/// `action_msgs/msg/GoalStatusArray` (built in).
pub(super) fn fixed_types() -> Result<(Arc<SrvType>, Arc<MsgType>), String> {
    let mut store = Store::new(Vec::new());
    let cancel = store
        .service("action_msgs/srv/CancelGoal")
        .map_err(|e| e.to_string())?;
    let status = store
        .message("action_msgs/msg/GoalStatusArray")
        .map_err(|e| e.to_string())?;
    Ok((cancel, status))
}

/// The codec of a request the bridge writes itself: all zero but the goal
/// id, which [`with_goal_id`] writes in place.
pub(super) fn zero_codec(m: &Arc<MsgType>) -> Result<Codec, String> {
    Plan::new(m, &[], &[]).map(|p| Codec::Cdr(Arc::new(p)))
}

/// One bound action: its endpoints on the wire.
pub(super) struct Action {
    pub(super) binding: ActionBinding,
    send_goal: (String, Endpoint),
    cancel_goal: (String, Endpoint),
    get_result: (String, Endpoint),
    feedback_key: String,
    status_key: String,
    /// The GetResult and CancelGoal requests: all zero but the goal id,
    /// which is written in place.
    get_result_request: Codec,
    cancel_request: Codec,
}

/// A goal in flight: the call's ticket owns it. Both transports keep
/// their goals so (`Goals`), and share what is made of their messages.
pub(super) struct Goal {
    pub(super) action: usize,
    pub(super) args: Vec<Value>,
    /// This attempt's goal id (a resume sends the goal again, anew).
    pub(super) uuid: [u8; 16],
    pub(super) attempt: u32,
    pub(super) paused: bool,
    /// The last status the status topic gave, for tracing changes only.
    pub(super) status: i8,
    pub(super) wait_until: Instant,
}

impl Goal {
    /// The first attempt of a call of action `action`.
    pub(super) fn new(
        action: usize,
        args: Vec<Value>,
        uuid: [u8; 16],
        wait_until: Instant,
    ) -> Goal {
        Goal {
            action,
            args,
            uuid,
            attempt: 0,
            paused: false,
            status: -1,
            wait_until,
        }
    }
}

/// The goals in flight, by the ticket of their call.
pub(super) type Goals = Mutex<BTreeMap<Ticket, Goal>>;

/// Locks `goals`, whatever a panicking holder left.
pub(super) fn lock(goals: &Goals) -> std::sync::MutexGuard<'_, BTreeMap<Ticket, Goal>> {
    goals.lock().unwrap_or_else(|e| e.into_inner())
}

/// What sending `ticket`'s goal needs: its action's index, its goal id,
/// its attempt and its arguments; `None` once the goal is gone.
pub(super) fn to_send(goals: &Goals, ticket: Ticket) -> Option<(usize, [u8; 16], u32, Vec<Value>)> {
    lock(goals)
        .get(&ticket)
        .map(|g| (g.action, g.uuid, g.attempt, g.args.clone()))
}

/// The bound actions and their goals in flight.
pub(super) struct Actions {
    pub(super) list: Vec<Action>,
    goals: Goals,
    /// The session's id: goal ids are derived from it, the ticket and the
    /// attempt, so they are unique across sessions and runs.
    zid: String,
    ros: bool,
}

/// A goal's status change, for the trace: `{"kind": "bridge", "action":
/// A, "ticket": T, "goal": S}`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalNote {
    /// The action's name.
    pub action: String,
    /// The call's ticket, or for a goal the program serves its id.
    pub ticket: Ticket,
    /// Whether the program serves the goal (`[actions.NAME]`).
    pub served: bool,
    /// `sent`, `accepted`, `rejected`, `executing`, `canceling`,
    /// `succeeded`, `canceled`, `aborted`, `paused`, `resent`, or
    /// `cancel sent`.
    pub status: String,
}

/// The goal id of a ticket's attempt: 16 bytes of XXH3-128 over the
/// session id, the ticket and the attempt.
pub(super) fn goal_id(zid: &str, ticket: Ticket, attempt: u32) -> [u8; 16] {
    keys::gid(&format!("{zid}/goal/{ticket}/{attempt}"))
}

/// Writes `uuid` over the first 16 body bytes (the goal id leads every
/// request of an action: `goal_id` or `goal_info.goal_id`).
pub(super) fn with_goal_id(mut payload: Vec<u8>, uuid: &[u8; 16]) -> Vec<u8> {
    if payload.len() >= 20 {
        payload[4..20].copy_from_slice(uuid);
    }
    payload
}

impl Actions {
    /// A query to one of an action's services (`(key, endpoint)`), with
    /// `payload`, ending after `ms` milliseconds unanswered.
    fn query<'a>(
        &self,
        session: &'a zenoh::Session,
        to: &(String, Endpoint),
        payload: Vec<u8>,
        ms: u64,
    ) -> zenoh::session::SessionGetBuilder<'a, 'static, zenoh::handlers::DefaultHandler> {
        to.1.query(
            session,
            to.0.clone(),
            payload,
            Duration::from_millis(ms),
            self.ros,
        )
    }

    /// Declares each action's five endpoints' tokens (ROS 2) and the plans
    /// of the requests the bridge writes itself.
    pub(super) fn open(
        session: &zenoh::Session,
        binding: &Binding,
        graph: &mut Graph,
    ) -> Result<Actions, super::BridgeError> {
        let s = &binding.session;
        let err = |e: String| super::BridgeError(format!("{}: {e}", binding.file));
        let (cancel, status) = fixed_types().map_err(err)?;
        let mut list = Vec::new();
        for ab in &binding.actions {
            let t = &ab.ty;
            let base = keys::qualify(&s.namespace, &ab.action);
            let name = |leaf: &str| format!("{base}/_action/{leaf}");
            let mut client = |leaf: &str, srv: &crate::iface::SrvType| {
                let n = name(leaf);
                let key = keys::service_key(s, &n, Some(srv));
                let gid = graph.service(session, binding, Entity::Client, &n, srv)?;
                Ok::<_, super::BridgeError>((key, Endpoint::new(gid)))
            };
            let send_goal = client("send_goal", &t.send_goal)?;
            let cancel_goal = client("cancel_goal", &cancel)?;
            let get_result = client("get_result", &t.get_result)?;
            let mut topic = |leaf: &str, m: &crate::iface::MsgType, qos: Qos| {
                let n = name(leaf);
                graph.topic(session, binding, Entity::Subscription, &n, m, qos)?;
                Ok::<_, super::BridgeError>(keys::topic_key(s, &n, Some(m)))
            };
            let feedback_key = topic("feedback", &t.feedback_message, Qos::DEFAULT)?;
            let status_key = topic("status", &status, STATUS_QOS)?;
            list.push(Action {
                binding: ab.clone(),
                send_goal,
                cancel_goal,
                get_result,
                feedback_key,
                status_key,
                get_result_request: zero_codec(&t.get_result.request).map_err(err)?,
                cancel_request: zero_codec(&cancel.request).map_err(err)?,
            });
        }
        Ok(Actions {
            list,
            goals: Mutex::new(BTreeMap::new()),
            zid: session.zid().to_string(),
            ros: s.protocol == crate::binding::Protocol::Ros2,
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<Ticket, Goal>> {
        lock(&self.goals)
    }

    /// The index of the action bound to extern `ext`.
    pub(super) fn of_extern(&self, ext: ExternId) -> Option<usize> {
        self.list.iter().position(|a| a.binding.ext == ext)
    }

    /// A call of action `i` with `args`: its goal goes out.
    pub(super) fn start(
        self: &Arc<Self>,
        session: &zenoh::Session,
        sh: &Arc<Shared>,
        retry: &Sender<Job>,
        i: usize,
        ticket: Ticket,
        args: Vec<Value>,
    ) {
        let wait = Duration::from_millis(self.list[i].binding.wait_ms);
        self.lock().insert(
            ticket,
            Goal::new(
                i,
                args,
                goal_id(&self.zid, ticket, 0),
                Instant::now() + wait,
            ),
        );
        self.send_goal(session, sh, retry, ticket);
    }

    /// Sends the current attempt of `ticket`'s goal.
    fn send_goal(
        self: &Arc<Self>,
        session: &zenoh::Session,
        sh: &Arc<Shared>,
        retry: &Sender<Job>,
        ticket: Ticket,
    ) {
        let Some((i, uuid, attempt, args)) = to_send(&self.goals, ticket) else {
            return;
        };
        let a = &self.list[i];
        let label = a.binding.action.clone();
        let payload = match a.binding.send_goal.encode(&args) {
            Ok(p) => with_goal_id(p, &uuid),
            Err(e) => {
                return self.fail(
                    sh,
                    ticket,
                    &label,
                    format!("the goal for `{label}` does not encode: {e}"),
                );
            }
        };
        sh.note(&label, ticket, if attempt == 0 { "sent" } else { "resent" });
        let get = self.query(
            session,
            &a.send_goal,
            payload,
            super::DEFAULT_ACTION_REPLY_MS,
        );
        let guard = GoalReply {
            actions: self.clone(),
            session: session.clone(),
            shared: sh.clone(),
            retry: retry.clone(),
            ticket,
            attempt,
            sent: Instant::now(),
            done: Mutex::new(false),
        };
        if let Err(e) = get.callback(move |r| guard.reply(r)).wait() {
            self.fail(
                sh,
                ticket,
                &label,
                format!("the goal for `{label}` was not sent: {e}"),
            );
        }
    }

    /// Asks for the result of `ticket`'s accepted goal.
    fn get_result(self: &Arc<Self>, session: &zenoh::Session, sh: &Arc<Shared>, ticket: Ticket) {
        let Some((i, uuid, attempt)) = self
            .lock()
            .get(&ticket)
            .map(|g| (g.action, g.uuid, g.attempt))
        else {
            return;
        };
        let a = &self.list[i];
        let label = a.binding.action.clone();
        let payload = match a.get_result_request.encode(&[]) {
            Ok(p) => with_goal_id(p, &uuid),
            Err(e) => return self.fail(sh, ticket, &label, e),
        };
        let get = self.query(session, &a.get_result, payload, a.binding.timeout_ms);
        let guard = ResultReply {
            actions: self.clone(),
            shared: sh.clone(),
            ticket,
            attempt,
            done: Mutex::new(false),
        };
        if let Err(e) = get.callback(move |r| guard.reply(r)).wait() {
            let why = format!("the result of `{label}` was not asked for: {e}");
            self.fail(sh, ticket, &label, why);
        }
    }

    /// Whether `attempt` of `ticket` is still the one that counts.
    fn current(&self, ticket: Ticket, attempt: u32) -> bool {
        self.lock()
            .get(&ticket)
            .is_some_and(|g| g.attempt == attempt && !g.paused)
    }

    fn forget(&self, ticket: Ticket) -> Option<Goal> {
        self.lock().remove(&ticket)
    }

    /// `ticket`'s goal is given up: forgotten, and its call failed with
    /// `why`.
    fn fail(&self, sh: &Shared, ticket: Ticket, label: &str, why: String) {
        self.forget(ticket);
        sh.complete(ticket, Err(why), label);
    }

    /// The VM cancelled (`cancel`), paused or resumed `ticket`'s call.
    pub(super) fn notify(
        self: &Arc<Self>,
        session: &zenoh::Session,
        sh: &Arc<Shared>,
        retry: &Sender<Job>,
        what: &str,
        ticket: Ticket,
    ) {
        match what {
            "cancel" => {
                if let Some(g) = self.forget(ticket) {
                    self.cancel_goal(session, sh, g.action, ticket, &g.uuid);
                }
            }
            "pause" => {
                let g = {
                    let mut goals = self.lock();
                    goals.get_mut(&ticket).map(|g| {
                        g.paused = true;
                        (g.action, g.uuid)
                    })
                };
                if let Some((i, uuid)) = g {
                    sh.note(&self.list[i].binding.action, ticket, "paused");
                    self.cancel_goal(session, sh, i, ticket, &uuid);
                }
            }
            "resume" => {
                let resumed = {
                    let mut goals = self.lock();
                    goals.get_mut(&ticket).filter(|g| g.paused).map(|g| {
                        g.paused = false;
                        g.attempt += 1;
                        g.uuid = goal_id(&self.zid, ticket, g.attempt);
                        g.status = -1;
                    })
                };
                if resumed.is_some() {
                    self.send_goal(session, sh, retry, ticket);
                }
            }
            _ => {}
        }
    }

    /// Asks the server to cancel the goal `uuid`; the answer is not
    /// waited for (the goal's status topic traces what became of it).
    fn cancel_goal(
        &self,
        session: &zenoh::Session,
        sh: &Shared,
        i: usize,
        ticket: Ticket,
        uuid: &[u8; 16],
    ) {
        let a = &self.list[i];
        let payload = match a.cancel_request.encode(&[]) {
            Ok(p) => with_goal_id(p, uuid),
            Err(e) => return sh.problem("cancel", &a.binding.action, e),
        };
        let get = self.query(
            session,
            &a.cancel_goal,
            payload,
            super::DEFAULT_ACTION_REPLY_MS,
        );
        match get.callback(|_| {}).wait() {
            Ok(()) => {
                sh.counters.notices.fetch_add(1, Relaxed);
                sh.note(&a.binding.action, ticket, "cancel sent");
            }
            Err(e) => sh.problem("cancel", &a.binding.action, e.to_string()),
        }
    }

    /// A feedback message on action `i`'s topic.
    pub(super) fn feedback(&self, sh: &Shared, i: usize, payload: &[u8]) {
        let a = &self.list[i];
        feedback(sh, &self.goals, i, &a.binding, &a.feedback_key, payload);
    }

    /// A status array on action `i`'s topic.
    pub(super) fn status(&self, sh: &Shared, i: usize, payload: &[u8]) {
        let a = &self.list[i];
        status(sh, &self.goals, i, &a.binding, &a.status_key, payload);
    }

    /// The feedback and status keys of action `i`.
    pub(super) fn topics(&self, i: usize) -> (&str, &str) {
        (&self.list[i].feedback_key, &self.list[i].status_key)
    }
}

/// A feedback message on the topic `key` of action `i` (`binding`): its
/// event, if the goal is one of ours and its call is not paused. Other
/// clients' goals share the topic; their feedback is not ours and is
/// skipped.
pub(super) fn feedback(
    sh: &Shared,
    goals: &Goals,
    i: usize,
    binding: &ActionBinding,
    key: &str,
    payload: &[u8],
) {
    let Some((event, codec)) = &binding.feedback else {
        return;
    };
    let Some(uuid) = payload.get(4..20) else {
        sh.counters.bad_messages.fetch_add(1, Relaxed);
        return sh.problem(
            "message",
            key,
            "a feedback message shorter than its goal id".into(),
        );
    };
    let ours = lock(goals)
        .values()
        .any(|g| g.action == i && !g.paused && g.uuid[..] == *uuid);
    if !ours {
        return;
    }
    sh.counters.received.fetch_add(1, Relaxed);
    match codec.decode(payload) {
        Ok(values) => sh.send(Input::Event(*event, values), key),
        Err(e) => {
            sh.counters.bad_messages.fetch_add(1, Relaxed);
            sh.problem("message", key, e);
        }
    }
}

/// A status array on the topic `key` of action `i`: each of our goals
/// whose status changed is traced.
pub(super) fn status(
    sh: &Shared,
    goals: &Goals,
    i: usize,
    binding: &ActionBinding,
    key: &str,
    payload: &[u8],
) {
    let Some(list) = goal_statuses(payload) else {
        sh.counters.bad_messages.fetch_add(1, Relaxed);
        return sh.problem(
            "message",
            key,
            "a GoalStatusArray that does not decode".into(),
        );
    };
    let mut changed = Vec::new();
    {
        let mut goals = lock(goals);
        for (uuid, status) in list {
            for (t, g) in goals.iter_mut() {
                if g.action == i && g.uuid == uuid && g.status != status {
                    g.status = status;
                    changed.push((*t, status));
                }
            }
        }
    }
    for (t, status) in changed {
        let name = STATUS.get(status as usize).copied().unwrap_or("unknown");
        sh.note(&binding.action, t, name);
    }
}

/// What a `GetResult` response (`payload`, CDR) makes of the call of goal
/// `g`: a named result, or for a bool extern whether it succeeded; a unit
/// extern's goal that did not succeed fails the call, as a named result's
/// does. The final status is traced, once (the status topic may have
/// said it first).
pub(super) fn outcome(
    sh: &Shared,
    a: &ActionBinding,
    g: &Goal,
    ticket: Ticket,
    payload: &[u8],
) -> Result<Value, String> {
    let label = &a.action;
    let values = a
        .get_result
        .decode(payload)
        .map_err(|e| format!("the result of `{label}` does not decode: {e}"))?;
    let status = match values.first() {
        Some(Value::Int(s)) => *s,
        _ => 0,
    };
    let name = STATUS.get(status as usize).copied().unwrap_or("unknown");
    if i64::from(g.status) != status {
        sh.note(label, ticket, name);
    }
    match (values.get(1), a.ret) {
        (Some(v), _) if status == SUCCEEDED => Ok(v.clone()),
        (None, Type::Bool) => Ok(Value::Int(i64::from(status == SUCCEEDED))),
        (None, _) if status == SUCCEEDED => Ok(Value::Int(0)),
        _ => Err(format!("the goal of `{label}` ended {name}")),
    }
}

/// The (goal id, status) pairs of a `GoalStatusArray` in CDR: a count,
/// then per goal its 16-byte id, its stamp (int32, uint32) and an int8.
fn goal_statuses(payload: &[u8]) -> Option<Vec<([u8; 16], i8)>> {
    let body = payload.get(4..)?;
    let le = payload.get(..2)? == [0, 1];
    let u32_at = |at: usize| -> Option<u32> {
        let b: [u8; 4] = body.get(at..at + 4)?.try_into().ok()?;
        Some(if le {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    };
    let n = u32_at(0)? as usize;
    // Each element takes 25 bytes at least: a count the payload cannot
    // hold is refused before anything is allocated.
    if n > body.len() / 25 {
        return None;
    }
    let mut at = 4;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let uuid: [u8; 16] = body.get(at..at + 16)?.try_into().ok()?;
        at += 16;
        at += (4 - at % 4) % 4;
        at += 8; // stamp
        let status = *body.get(at)? as i8;
        at += 1;
        out.push((uuid, status));
    }
    Some(out)
}

/// The SendGoal reply: accepted (then the result is asked for) or not.
/// zenoh drops it when the query ends: with no reply, no server answered
/// (asked again while the call waits for it) or it did not in time.
struct GoalReply {
    actions: Arc<Actions>,
    session: zenoh::Session,
    shared: Arc<Shared>,
    retry: Sender<Job>,
    ticket: Ticket,
    attempt: u32,
    sent: Instant,
    done: Mutex<bool>,
}

impl GoalReply {
    fn label(&self) -> String {
        self.actions
            .lock()
            .get(&self.ticket)
            .map_or_else(String::new, |g| {
                self.actions.list[g.action].binding.action.clone()
            })
    }

    fn reply(&self, reply: zenoh::query::Reply) {
        *self.done.lock().unwrap_or_else(|e| e.into_inner()) = true;
        if !self.actions.current(self.ticket, self.attempt) {
            return;
        }
        let label = self.label();
        let accepted = match reply.result() {
            Ok(sample) => match sample.payload().to_bytes().get(4) {
                Some(1) => Ok(true),
                Some(0) => Ok(false),
                _ => Err(format!(
                    "the SendGoal response of `{label}` does not decode"
                )),
            },
            Err(e) => Err(format!(
                "`{label}` refused the goal: {}",
                e.payload().try_to_string().unwrap_or_default()
            )),
        };
        match accepted {
            Ok(true) => {
                self.shared.note(&label, self.ticket, "accepted");
                self.actions
                    .get_result(&self.session, &self.shared, self.ticket);
            }
            Ok(false) => {
                self.actions.forget(self.ticket);
                self.shared.note(&label, self.ticket, "rejected");
                self.shared.complete(
                    self.ticket,
                    Err(format!("the goal was rejected by `{label}`")),
                    &label,
                );
            }
            Err(e) => {
                self.actions.forget(self.ticket);
                self.shared.complete(self.ticket, Err(e), &label);
            }
        }
    }
}

impl Drop for GoalReply {
    fn drop(&mut self) {
        if *self.done.get_mut().unwrap_or_else(|e| e.into_inner())
            || !self.actions.current(self.ticket, self.attempt)
        {
            return;
        }
        let label = self.label();
        let early = self.sent.elapsed() + NO_SERVER_MARGIN
            < Duration::from_millis(super::DEFAULT_ACTION_REPLY_MS);
        let waiting = self
            .actions
            .lock()
            .get(&self.ticket)
            .is_some_and(|g| Instant::now() + WAIT_RETRY <= g.wait_until);
        if early && waiting {
            let (actions, shared, retry, ticket) = (
                self.actions.clone(),
                self.shared.clone(),
                self.retry.clone(),
                self.ticket,
            );
            let job = Job::Later(Box::new(move |session: &zenoh::Session| {
                actions.send_goal(session, &shared, &retry, ticket);
            }));
            if self.retry.send(job).is_ok() {
                return;
            }
        }
        self.actions.forget(self.ticket);
        let why = if early {
            format!("the action server `{label}` is not available: no server answers its send_goal (`wait_ms` waits for one)")
        } else {
            format!(
                "`{label}` did not answer the goal within {} ms",
                super::DEFAULT_ACTION_REPLY_MS
            )
        };
        self.shared.complete(self.ticket, Err(why), &label);
    }
}

/// The GetResult reply: the goal's final status and result.
struct ResultReply {
    actions: Arc<Actions>,
    shared: Arc<Shared>,
    ticket: Ticket,
    attempt: u32,
    done: Mutex<bool>,
}

impl ResultReply {
    fn reply(&self, reply: zenoh::query::Reply) {
        *self.done.lock().unwrap_or_else(|e| e.into_inner()) = true;
        if !self.actions.current(self.ticket, self.attempt) {
            // A paused goal's result (canceled), or a resumed one's old.
            return;
        }
        let Some(g) = self.actions.forget(self.ticket) else {
            return;
        };
        let a = &self.actions.list[g.action];
        let label = a.binding.action.clone();
        let result = match reply.result() {
            Err(e) => Err(format!(
                "`{label}` gave no result: {}",
                e.payload().try_to_string().unwrap_or_default()
            )),
            Ok(sample) => outcome(
                &self.shared,
                &a.binding,
                &g,
                self.ticket,
                &sample.payload().to_bytes(),
            ),
        };
        self.shared.complete(self.ticket, result, &label);
    }
}

impl Drop for ResultReply {
    fn drop(&mut self) {
        if *self.done.get_mut().unwrap_or_else(|e| e.into_inner())
            || !self.actions.current(self.ticket, self.attempt)
        {
            return;
        }
        let Some(g) = self.actions.forget(self.ticket) else {
            return;
        };
        let a = &self.actions.list[g.action];
        let label = a.binding.action.clone();
        self.shared.complete(
            self.ticket,
            Err(format!(
                "`{label}` gave no result within {} ms",
                a.binding.timeout_ms
            )),
            &label,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_status_arrays_decode_and_lie_about_nothing() {
        let mut p = vec![0, 1, 0, 0, 2, 0, 0, 0];
        // As CDR lays it out: the id's bytes unaligned, the stamp aligned
        // to 4 (three bytes of padding after the first goal's status).
        for (id, status) in [(7u8, 2u8), (9, 4)] {
            p.extend([id; 16]);
            while (p.len() - 4) % 4 != 0 {
                p.push(0);
            }
            p.extend([1, 0, 0, 0, 2, 0, 0, 0]); // stamp
            p.push(status);
        }
        assert_eq!(goal_statuses(&p), Some(vec![([7; 16], 2), ([9; 16], 4)]));
        // A count the payload cannot hold is refused, not allocated.
        assert_eq!(goal_statuses(&[0, 1, 0, 0, 255, 255, 255, 255]), None);
        assert_eq!(goal_statuses(&p[..30]), None);
    }

    #[test]
    fn goal_ids_differ_by_session_ticket_and_attempt() {
        let a = goal_id("z1", 1, 0);
        assert_ne!(a, goal_id("z2", 1, 0));
        assert_ne!(a, goal_id("z1", 2, 0));
        assert_ne!(a, goal_id("z1", 1, 1));
        let p = with_goal_id(
            vec![
                0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 5,
            ],
            &a,
        );
        assert_eq!(&p[4..20], &a);
        assert_eq!(p[20], 5);
    }
}
