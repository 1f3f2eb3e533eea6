//! What the bridge's threads and zenoh's callbacks share: the counters,
//! the problems and notes for the host, the queue to the VM, and a ROS 2
//! endpoint's identity on the wire (gid, sequence numbers, attachment).

use super::*;

#[derive(Default)]
pub(super) struct Counters {
    pub(super) received: AtomicU64,
    pub(super) bad_messages: AtomicU64,
    pub(super) inputs_dropped: AtomicU64,
    pub(super) published: AtomicU64,
    pub(super) publish_dropped: AtomicU64,
    pub(super) publish_failed: AtomicU64,
    pub(super) calls: AtomicU64,
    pub(super) replies: AtomicU64,
    pub(super) calls_failed: AtomicU64,
    pub(super) late_replies: AtomicU64,
    pub(super) notices: AtomicU64,
    pub(super) problems_unreported: AtomicU64,
    pub(super) clock_messages: AtomicU64,
    pub(super) requests: AtomicU64,
    pub(super) answered: AtomicU64,
    pub(super) requests_failed: AtomicU64,
    pub(super) answers_unknown: AtomicU64,
}

/// The state shared with zenoh's callbacks.
pub(super) struct Shared {
    pub(super) counters: Counters,
    pub(super) problems: Mutex<Vec<Problem>>,
    /// Action goals' status changes since the last take.
    pub(super) notes: Mutex<Vec<GoalNote>>,
    /// Where inputs go: set by [`Bridge::start`].
    pub(super) inbound: std::sync::OnceLock<Inbound>,
    /// Calls sent and not yet completed: ticket → extern.
    pub(super) outstanding: Mutex<BTreeMap<Ticket, ExternId>>,
}

impl Shared {
    pub(super) fn problem(&self, what: &'static str, topic: &str, reason: String) {
        let mut p = self.problems.lock().unwrap_or_else(|e| e.into_inner());
        if p.len() < MAX_PROBLEMS {
            p.push(Problem {
                what,
                topic: topic.to_owned(),
                reason,
            });
        } else {
            self.counters.problems_unreported.fetch_add(1, Relaxed);
        }
    }

    /// Notes a goal's status change for the trace (bounded as problems are).
    pub(super) fn note(&self, action: &str, ticket: Ticket, status: &str) {
        self.note_of(action, ticket, status, false);
    }

    /// As [`Shared::note`], for a goal the program serves (by its id).
    pub(super) fn note_served(&self, action: &str, id: u64, status: &str) {
        self.note_of(action, id, status, true);
    }

    pub(super) fn note_of(&self, action: &str, ticket: Ticket, status: &str, served: bool) {
        let mut n = self.notes.lock().unwrap_or_else(|e| e.into_inner());
        if n.len() < MAX_PROBLEMS {
            n.push(GoalNote {
                action: action.to_owned(),
                ticket,
                served,
                status: status.to_owned(),
            });
        } else {
            self.counters.problems_unreported.fetch_add(1, Relaxed);
        }
    }

    /// Hands `input` to the VM's queue, or says why not.
    pub(super) fn try_send(&self, input: Input) -> Result<(), String> {
        match self.inbound.get() {
            Some(f) => f(input),
            None => Err("the bridge was not started".into()),
        }
    }

    pub(super) fn send(&self, input: Input, topic: &str) {
        let sent = match self.inbound.get() {
            Some(f) => f(input),
            None => Err("the bridge was not started".into()),
        };
        if let Err(why) = sent {
            self.counters.inputs_dropped.fetch_add(1, Relaxed);
            self.problem("input", topic, why);
        }
    }

    /// Completes `ticket` unless it was cancelled (or completed) already.
    pub(super) fn complete(&self, ticket: Ticket, result: Result<Value, String>, service: &str) {
        let live = self
            .outstanding
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&ticket)
            .is_some();
        if !live {
            self.counters.late_replies.fetch_add(1, Relaxed);
            self.problem(
                "reply",
                service,
                format!("call {ticket} was cancelled or completed already"),
            );
            return;
        }
        if result.is_ok() {
            self.counters.replies.fetch_add(1, Relaxed);
        } else {
            self.counters.calls_failed.fetch_add(1, Relaxed);
        }
        self.send(Input::Complete(ticket, result), service);
    }
}

/// rmw_zenoh's attachment on every message and query: sequence number,
/// source timestamp (ns) and the 16-byte source gid.
pub(super) fn attachment(seq: i64, gid: &[u8; 16]) -> ZBytes {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64);
    zenoh_ext::z_serialize(&(seq, now, *gid))
}

/// The (sequence number, source timestamp, gid) of an rmw_zenoh
/// attachment, if it is one.
pub(super) fn attachment_of(a: &ZBytes) -> Option<(i64, i64, [u8; 16])> {
    zenoh_ext::z_deserialize(a).ok()
}

/// One ROS 2 endpoint's identity on the wire: its gid (from its liveliness
/// token) and its own sequence numbers, from 1, as rmw_zenoh numbers each
/// publisher's and client's.
pub(super) struct Endpoint {
    pub(super) gid: [u8; 16],
    pub(super) seq: AtomicU64,
}

impl Endpoint {
    pub(super) fn new(gid: [u8; 16]) -> Endpoint {
        Endpoint {
            gid,
            seq: AtomicU64::new(1),
        }
    }

    /// The next attachment, or none outside ROS 2.
    pub(super) fn next(&self, ros: bool) -> Option<ZBytes> {
        ros.then(|| attachment(self.seq.fetch_add(1, Relaxed) as i64, &self.gid))
    }

    /// A query from this endpoint to `key`, carrying `payload` and, under
    /// ROS 2, the next attachment; unanswered after `timeout` it ends.
    pub(super) fn query<'a>(
        &self,
        session: &'a zenoh::Session,
        key: String,
        payload: impl Into<ZBytes>,
        timeout: Duration,
        ros: bool,
    ) -> zenoh::session::SessionGetBuilder<'a, 'static, zenoh::handlers::DefaultHandler> {
        let get = session.get(key).payload(payload).timeout(timeout);
        match self.next(ros) {
            Some(a) => get.attachment(a),
            None => get,
        }
    }
}
