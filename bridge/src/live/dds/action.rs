//! Actions the program calls, over DDS: rcl_action's three services
//! (`rq/<action>/_action/send_goalRequest`, `cancel_goal…`, `get_result…`,
//! each with its `rr/…Reply`) and two topics (`rt/<action>/_action/feedback`
//! and `…/status`), typed `pkg::action::dds_::Name_SendGoal_Request_` and so
//! on, as rmw_cyclonedds names them. The goal's life is the zenoh bridge's
//! (`live/action.rs`, whose goal book, feedback, status and result rules
//! this shares): a quit cancels the goal, a pause cancels it and the resume
//! sends it again under a new goal id.

use super::{dds_topic, Dds, Requester, Then};
use crate::binding::{ActionBinding, Binding};
use crate::codec::Codec;
use crate::iface::dds_name;
use crate::live::action::{self as common, goal_id, with_goal_id, Goal, Goals};
use crate::live::{BridgeError, Shared, DEFAULT_ACTION_REPLY_MS};
use crate::qos::Qos;
use rpl_bytecode::ids::ExternId;
use rpl_bytecode::Value;
use rpl_vm::Ticket;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Mutex;
use std::time::Instant;

/// One bound action's requesters and the requests the bridge writes.
struct DdsAction {
    binding: ActionBinding,
    send_goal: Requester,
    cancel_goal: Requester,
    get_result: Requester,
    get_result_request: Codec,
    cancel_request: Codec,
}

/// The actions the program calls over DDS, and their goals in flight.
pub(super) struct DdsActions {
    list: Vec<DdsAction>,
    goals: Goals,
    /// Goal ids derive from it (the participant's), the ticket and the
    /// attempt.
    zid: String,
    /// `action_msgs/srv/CancelGoal`.
    cancel_srv: String,
    /// `action_msgs/msg/GoalStatusArray`, as a DDS type name.
    status_type: String,
}

impl DdsActions {
    /// Each action's three requesters (made by `requester(name, srv)`).
    pub(super) fn open(
        binding: &Binding,
        zid: &str,
        requester: &mut impl FnMut(&str, &str) -> Result<Requester, BridgeError>,
    ) -> Result<DdsActions, BridgeError> {
        let err = |e: String| BridgeError(format!("{}: {e}", binding.file));
        let (cancel, status) = common::fixed_types().map_err(err)?;
        let mut list = Vec::new();
        for ab in &binding.actions {
            let t = &ab.ty;
            let name = |leaf: &str| format!("{}/_action/{leaf}", ab.action);
            list.push(DdsAction {
                binding: ab.clone(),
                send_goal: requester(&name("send_goal"), &t.send_goal.name)?,
                cancel_goal: requester(&name("cancel_goal"), &cancel.name)?,
                get_result: requester(&name("get_result"), &t.get_result.name)?,
                get_result_request: common::zero_codec(&t.get_result.request).map_err(err)?,
                cancel_request: common::zero_codec(&cancel.request).map_err(err)?,
            });
        }
        Ok(DdsActions {
            list,
            goals: Mutex::new(BTreeMap::new()),
            zid: zid.to_owned(),
            cancel_srv: cancel.name.clone(),
            status_type: dds_name(&status.name),
        })
    }

    /// The reply readers to make: (service name, service type, client id).
    pub(super) fn replies(&self) -> Vec<(String, String, u64)> {
        let mut out = Vec::new();
        for a in &self.list {
            let t = &a.binding.ty;
            let name = |leaf: &str| format!("{}/_action/{leaf}", a.binding.action);
            out.push((name("send_goal"), t.send_goal.name.clone(), a.send_goal.id));
            out.push((
                name("cancel_goal"),
                self.cancel_srv.clone(),
                a.cancel_goal.id,
            ));
            out.push((
                name("get_result"),
                t.get_result.name.clone(),
                a.get_result.id,
            ));
        }
        out
    }

    /// The topic readers to make, (topic, type, QoS): per action its
    /// feedback, then its status.
    pub(super) fn topics(&self, namespace: &str) -> Vec<(String, String, Qos)> {
        let mut out = Vec::new();
        for a in &self.list {
            let topic = |leaf: &str| {
                dds_topic(
                    "rt",
                    namespace,
                    &format!("{}/_action/{leaf}", a.binding.action),
                )
            };
            out.push((
                topic("feedback"),
                dds_name(&a.binding.ty.feedback_message.name),
                Qos::DEFAULT,
            ));
            out.push((
                topic("status"),
                self.status_type.clone(),
                common::STATUS_QOS,
            ));
        }
        out
    }

    /// Action `i`'s `wait_ms`, and the request topic whose reader shows
    /// its server is up.
    pub(super) fn wait(&self, i: usize) -> (u64, String) {
        let a = &self.list[i];
        (a.binding.wait_ms, a.send_goal.topic.clone())
    }

    /// The index of the action bound to extern `ext`.
    pub(super) fn of_extern(&self, ext: ExternId) -> Option<usize> {
        self.list.iter().position(|a| a.binding.ext == ext)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<Ticket, Goal>> {
        common::lock(&self.goals)
    }

    fn current(&self, ticket: Ticket, attempt: u32) -> bool {
        self.lock()
            .get(&ticket)
            .is_some_and(|g| g.attempt == attempt && !g.paused)
    }

    /// `ticket`'s goal is given up: forgotten, and its call failed with
    /// `why`.
    fn fail(&self, sh: &Shared, ticket: Ticket, label: &str, why: String) {
        self.forget(ticket);
        sh.complete(ticket, Err(why), label);
    }

    fn forget(&self, ticket: Ticket) -> Option<Goal> {
        self.lock().remove(&ticket)
    }

    fn label(&self, i: usize) -> &str {
        &self.list[i].binding.action
    }

    /// A call of action `i`: its goal goes out.
    pub(super) fn start(&self, d: &Dds, sh: &Shared, i: usize, ticket: Ticket, args: Vec<Value>) {
        let uuid = goal_id(&self.zid, ticket, 0);
        self.lock()
            .insert(ticket, Goal::new(i, args, uuid, Instant::now()));
        self.send_goal(d, sh, ticket);
    }

    /// Sends the current attempt of `ticket`'s goal.
    fn send_goal(&self, d: &Dds, sh: &Shared, ticket: Ticket) {
        let Some((i, uuid, attempt, args)) = common::to_send(&self.goals, ticket) else {
            return;
        };
        let a = &self.list[i];
        let label = self.label(i);
        let sent = a
            .binding
            .send_goal
            .encode(&args)
            .map_err(|e| format!("the goal for `{label}` does not encode: {e}"))
            .and_then(|p| {
                sh.note(label, ticket, if attempt == 0 { "sent" } else { "resent" });
                d.request(
                    &a.send_goal,
                    with_goal_id(p, &uuid),
                    ticket,
                    Then::Goal(i, attempt),
                    DEFAULT_ACTION_REPLY_MS,
                )
            });
        if let Err(e) = sent {
            self.fail(sh, ticket, label, e);
        }
    }

    /// A reply to one of an action's requests (`body` without the header).
    pub(super) fn replied(&self, d: &Dds, sh: &Shared, ticket: Ticket, then: Then, body: &[u8]) {
        match then {
            Then::Goal(i, attempt) => {
                if !self.current(ticket, attempt) {
                    return;
                }
                let label = self.label(i);
                match body.get(4) {
                    Some(1) => {
                        sh.note(label, ticket, "accepted");
                        self.get_result(d, sh, i, ticket);
                    }
                    Some(0) => {
                        sh.note(label, ticket, "rejected");
                        let why = format!("the goal was rejected by `{label}`");
                        self.fail(sh, ticket, label, why);
                    }
                    _ => {
                        sh.counters.bad_messages.fetch_add(1, Relaxed);
                        let why = format!("the SendGoal response of `{label}` does not decode");
                        self.fail(sh, ticket, label, why);
                    }
                }
            }
            Then::Result(i, attempt) => {
                // A paused goal's result (canceled), or a resumed one's
                // old, is not the call's.
                if !self.current(ticket, attempt) {
                    return;
                }
                let Some(g) = self.forget(ticket) else {
                    return;
                };
                let a = &self.list[i].binding;
                let result = common::outcome(sh, a, &g, ticket, body);
                sh.complete(ticket, result, &a.action);
            }
            // The answer to a cancel is not waited for: the status topic
            // traces what became of the goal.
            Then::Cancel(_) | Then::Call(_) => {}
        }
    }

    /// Asks for the result of `ticket`'s accepted goal.
    fn get_result(&self, d: &Dds, sh: &Shared, i: usize, ticket: Ticket) {
        let Some((uuid, attempt)) = self.lock().get(&ticket).map(|g| (g.uuid, g.attempt)) else {
            return;
        };
        let a = &self.list[i];
        let sent = a.get_result_request.encode(&[]).and_then(|p| {
            d.request(
                &a.get_result,
                with_goal_id(p, &uuid),
                ticket,
                Then::Result(i, attempt),
                a.binding.timeout_ms,
            )
        });
        if let Err(e) = sent {
            self.fail(sh, ticket, self.label(i), e);
        }
    }

    /// A request of `ticket` that had no reply in time.
    pub(super) fn expired(&self, sh: &Shared, ticket: Ticket, then: Then) {
        let (i, why) = match then {
            Then::Goal(i, attempt) if self.current(ticket, attempt) => (
                i,
                format!(
                    "`{}` did not answer the goal within {DEFAULT_ACTION_REPLY_MS} ms (is its action server up?)",
                    self.label(i)
                ),
            ),
            Then::Result(i, attempt) if self.current(ticket, attempt) => (
                i,
                format!(
                    "`{}` gave no result within {} ms",
                    self.label(i),
                    self.list[i].binding.timeout_ms
                ),
            ),
            Then::Cancel(i) => {
                return sh.problem(
                    "cancel",
                    self.label(i),
                    format!("no answer to the cancel of call {ticket}'s goal"),
                );
            }
            _ => return,
        };
        self.forget(ticket);
        sh.complete(ticket, Err(why), self.label(i));
    }

    /// The VM cancelled, paused or resumed `ticket`'s call.
    pub(super) fn notify(&self, d: &Dds, sh: &Shared, what: &str, ticket: Ticket) {
        match what {
            "cancel" => {
                if let Some(g) = self.forget(ticket) {
                    self.cancel_goal(d, sh, g.action, ticket, &g.uuid);
                }
            }
            "pause" => {
                let g = self.lock().get_mut(&ticket).map(|g| {
                    g.paused = true;
                    (g.action, g.uuid)
                });
                if let Some((i, uuid)) = g {
                    sh.note(self.label(i), ticket, "paused");
                    self.cancel_goal(d, sh, i, ticket, &uuid);
                }
            }
            "resume" => {
                let resumed = self.lock().get_mut(&ticket).filter(|g| g.paused).map(|g| {
                    g.paused = false;
                    g.attempt += 1;
                    g.uuid = goal_id(&self.zid, ticket, g.attempt);
                    g.status = -1;
                });
                if resumed.is_some() {
                    self.send_goal(d, sh, ticket);
                }
            }
            _ => {}
        }
    }

    /// Asks the server to cancel the goal `uuid`.
    fn cancel_goal(&self, d: &Dds, sh: &Shared, i: usize, ticket: Ticket, uuid: &[u8; 16]) {
        let a = &self.list[i];
        let sent = a.cancel_request.encode(&[]).and_then(|p| {
            d.request(
                &a.cancel_goal,
                with_goal_id(p, uuid),
                ticket,
                Then::Cancel(i),
                DEFAULT_ACTION_REPLY_MS,
            )
        });
        match sent {
            Ok(()) => {
                sh.counters.notices.fetch_add(1, Relaxed);
                sh.note(self.label(i), ticket, "cancel sent");
            }
            Err(e) => sh.problem("cancel", self.label(i), e),
        }
    }

    /// A feedback message on action `i`'s topic.
    pub(super) fn feedback(&self, sh: &Shared, i: usize, topic: &str, payload: &[u8]) {
        common::feedback(sh, &self.goals, i, &self.list[i].binding, topic, payload);
    }

    /// A status array on action `i`'s topic.
    pub(super) fn status(&self, sh: &Shared, i: usize, topic: &str, payload: &[u8]) {
        common::status(sh, &self.goals, i, &self.list[i].binding, topic, payload);
    }
}
