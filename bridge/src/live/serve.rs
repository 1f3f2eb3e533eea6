//! Services the program serves (`[services.NAME]`): a queryable on the
//! service key turns each request into an occurrence of `@NAME(id, …)`;
//! the program answers by calling the reply extern with that id, and the
//! publisher thread sends the reply, with rmw_zenoh's attachment (the
//! request's sequence number and the client's gid). A request that cannot
//! be taken (too many waiting, a payload that does not decode, a full
//! input queue) or that is not answered within its timeout gets an error
//! reply; each is counted and traced.

use super::{attachment_of, Shared};
use crate::binding::ServeBinding;
use rpl_bytecode::Value;
use rpl_vm::Input;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Requests waiting for the program's answer, at most: one more gets an
/// error reply at once, so the map stays bounded whatever the clients do.
pub const MAX_WAITING: usize = 1024;

/// One request waiting for its answer.
struct Waiting {
    query: zenoh::query::Query,
    /// The client's sequence number and gid, echoed in the reply.
    seq: i64,
    gid: [u8; 16],
    deadline: Instant,
    service: usize,
}

/// The served services and their waiting requests.
pub(super) struct Served {
    pub(super) services: Vec<Service>,
    waiting: Mutex<BTreeMap<u64, Waiting>>,
    next_id: std::sync::atomic::AtomicU64,
    ros: bool,
}

/// One served service.
pub(super) struct Service {
    pub(super) binding: ServeBinding,
    pub(super) key: String,
}

impl Served {
    pub(super) fn new(services: Vec<Service>, ros: bool) -> Served {
        Served {
            services,
            waiting: Mutex::new(BTreeMap::new()),
            next_id: std::sync::atomic::AtomicU64::new(1),
            ros,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<u64, Waiting>> {
        self.waiting.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A request to service `i`: taken as an event, or answered with an
    /// error at once.
    pub(super) fn request(&self, sh: &Shared, i: usize, query: zenoh::query::Query) {
        let s = &self.services[i];
        sh.counters.requests.fetch_add(1, Relaxed);
        let (seq, gid) = query
            .attachment()
            .and_then(attachment_of)
            .map_or((0, [0; 16]), |(seq, _, gid)| (seq, gid));
        let payload = query
            .payload()
            .map(|p| p.to_bytes().to_vec())
            .unwrap_or_default();
        let values = match s.binding.request.decode(&payload) {
            Ok(v) => v,
            Err(e) => {
                return self.refuse(
                    sh,
                    &s.key,
                    query,
                    format!("the request does not decode: {e}"),
                );
            }
        };
        self.expire(sh);
        let id = self.next_id.fetch_add(1, Relaxed);
        {
            let mut w = self.lock();
            if w.len() >= MAX_WAITING {
                drop(w);
                return self.refuse(
                    sh,
                    &s.key,
                    query,
                    format!("{MAX_WAITING} requests are waiting for the program already"),
                );
            }
            w.insert(
                id,
                Waiting {
                    query,
                    seq,
                    gid,
                    deadline: Instant::now() + Duration::from_millis(s.binding.timeout_ms),
                    service: i,
                },
            );
        }
        let mut args = Vec::with_capacity(values.len() + 1);
        args.push(Value::Int(id as i64));
        args.extend(values);
        if let Err(why) = sh.try_send(Input::Event(s.binding.event, args)) {
            if let Some(w) = self.lock().remove(&id) {
                self.refuse(
                    sh,
                    &s.key,
                    w.query,
                    format!("the program cannot take it: {why}"),
                );
            }
        }
    }

    /// Sends the program's answer to request `id` (on the publisher
    /// thread). An id that waits for nothing (answered already, expired,
    /// never given) is counted and traced.
    pub(super) fn answer(
        &self,
        sh: &Shared,
        reply: &str,
        id: i64,
        payload: Result<Vec<u8>, String>,
    ) {
        let Some(w) = u64::try_from(id)
            .ok()
            .and_then(|id| self.lock().remove(&id))
        else {
            sh.counters.answers_unknown.fetch_add(1, Relaxed);
            sh.problem(
                "reply",
                reply,
                format!("request {id} is not waiting (answered already, expired, or never made)"),
            );
            return;
        };
        let key = self.services[w.service].key.clone();
        match payload {
            Ok(p) => {
                let mut r = w.query.reply(w.query.key_expr().clone(), p);
                if self.ros {
                    r = r.attachment(super::attachment(w.seq, &w.gid));
                }
                match r.wait() {
                    Ok(()) => {
                        sh.counters.answered.fetch_add(1, Relaxed);
                    }
                    Err(e) => {
                        sh.counters.requests_failed.fetch_add(1, Relaxed);
                        sh.problem("reply", &key, format!("the reply was not sent: {e}"));
                    }
                }
            }
            Err(e) => self.refuse(
                sh,
                &key,
                w.query,
                format!("the program's answer does not encode: {e}"),
            ),
        }
    }

    /// Answers with an error every request past its deadline.
    pub(super) fn expire(&self, sh: &Shared) {
        let now = Instant::now();
        let late: Vec<(u64, Waiting)> = {
            let mut w = self.lock();
            let ids: Vec<u64> = w
                .iter()
                .filter(|(_, x)| x.deadline <= now)
                .map(|(id, _)| *id)
                .collect();
            ids.into_iter()
                .filter_map(|id| w.remove(&id).map(|x| (id, x)))
                .collect()
        };
        for (id, w) in late {
            let s = &self.services[w.service];
            let why = format!(
                "request {id} was not answered within {} ms",
                s.binding.timeout_ms
            );
            self.refuse(sh, &s.key, w.query, why);
        }
    }

    /// Answers every request still waiting with an error: the run stops.
    pub(super) fn refuse_all(&self, sh: &Shared) {
        let all = std::mem::take(&mut *self.lock());
        for (_, w) in all {
            let key = self.services[w.service].key.clone();
            self.refuse(sh, &key, w.query, "the run stopped before answering".into());
        }
    }

    /// Answers `query` with an error (`why`), counted and traced. zenoh's
    /// error replies carry no attachment, so the request's sequence number
    /// and gid are not echoed: a ROS client sees no response and times
    /// out.
    fn refuse(&self, sh: &Shared, key: &str, query: zenoh::query::Query, why: String) {
        sh.counters.requests_failed.fetch_add(1, Relaxed);
        let _ = query.reply_err(why.clone()).wait();
        sh.problem("request", key, why);
    }
}
