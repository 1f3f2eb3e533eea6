//! Async externs as zenoh queries: one call's query, its reply handler,
//! and the thread that sends again a query that found no server.

use super::*;

pub(super) struct Call {
    pub(super) binding: CallBinding,
    pub(super) key: String,
    pub(super) ret: Type,
    /// The client's gid and sequence numbers.
    pub(super) endpoint: Endpoint,
    /// Which of [`Bridge::notices`] takes its notices.
    pub(super) control: Option<usize>,
}

/// One call's query: sent once, and again while it waits for its service.
pub(super) struct Query {
    pub(super) ticket: Ticket,
    pub(super) call: Arc<Call>,
    pub(super) payload: Vec<u8>,
    /// Until when a query that finds no server is sent again.
    pub(super) wait_until: Instant,
    pub(super) retry: Sender<Job>,
}

/// What the [`Retrier`] is told.
pub(super) enum Job {
    /// Send this query again, [`WAIT_RETRY`] from now.
    Retry(Arc<Query>),
    /// Run this [`WAIT_RETRY`] from now (an action's goal, sent again while
    /// it waits for its server).
    Later(Later),
    /// The bridge is closing.
    Stop,
}

/// Work for the [`Retrier`]'s thread, given the session.
pub(super) type Later = Box<dyn FnOnce(&zenoh::Session) + Send>;

/// Sends `q` as a zenoh query; its [`Reply`] completes the call.
pub(super) fn send_query(session: &zenoh::Session, shared: &Arc<Shared>, ros: bool, q: Arc<Query>) {
    let key = q.call.key.clone();
    let timeout = Duration::from_millis(q.call.binding.timeout_ms);
    let get = q
        .call
        .endpoint
        .query(session, key.clone(), q.payload.clone(), timeout, ros);
    let ticket = q.ticket;
    let guard = Reply {
        query: q,
        sent: Instant::now(),
        shared: shared.clone(),
        done: Mutex::new(false),
    };
    if let Err(e) = get.callback(move |reply| guard.reply(reply)).wait() {
        shared.complete(ticket, Err(format!("query to `{key}` not sent: {e}")), &key);
    }
}

/// The thread that sends again the queries of calls waiting for their
/// service (`wait_ms`), each [`WAIT_RETRY`] after the last found none.
pub(super) struct Retrier {
    pub(super) tx: Sender<Job>,
    pub(super) thread: Option<std::thread::JoinHandle<()>>,
}

impl Retrier {
    pub(super) fn start(session: zenoh::Session, shared: Arc<Shared>, ros: bool) -> Retrier {
        let (tx, rx) = crossbeam_channel::unbounded::<Job>();
        let thread = std::thread::Builder::new()
            .name("rpl-wait-for-service".into())
            .spawn(move || {
                let mut due: std::collections::VecDeque<(Instant, Job)> =
                    std::collections::VecDeque::new();
                loop {
                    let next = due.front().map(|d| d.0);
                    let got = match next {
                        Some(t) => rx.recv_timeout(t.saturating_duration_since(Instant::now())),
                        None => rx
                            .recv()
                            .map_err(|_| crossbeam_channel::RecvTimeoutError::Disconnected),
                    };
                    match got {
                        Ok(Job::Stop) => return,
                        Ok(job) => due.push_back((Instant::now() + WAIT_RETRY, job)),
                        Err(crossbeam_channel::RecvTimeoutError::Timeout) => {}
                        Err(crossbeam_channel::RecvTimeoutError::Disconnected) => return,
                    }
                    while due.front().is_some_and(|d| d.0 <= Instant::now()) {
                        let Some((_, job)) = due.pop_front() else {
                            break;
                        };
                        let q = match job {
                            Job::Retry(q) => q,
                            Job::Later(f) => {
                                f(&session);
                                continue;
                            }
                            Job::Stop => return,
                        };
                        let live = shared
                            .outstanding
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .contains_key(&q.ticket);
                        if live {
                            send_query(&session, &shared, ros, q);
                        }
                    }
                }
            })
            .ok();
        Retrier { tx, thread }
    }

    /// Ends the thread; calls still waiting are dropped with it (the run
    /// has stopped, and [`Bridge::cancel_in_flight`] told their servers).
    pub(super) fn stop(&mut self) {
        if let Some(t) = self.thread.take() {
            let _ = self.tx.send(Job::Stop);
            let _ = t.join();
        }
    }
}

/// One query's reply handler. zenoh drops it when the query ends: with no
/// reply by then, the call failed: at once, no server (sent again while
/// the call waits for its service); at the timeout, no reply in time.
pub(super) struct Reply {
    pub(super) query: Arc<Query>,
    pub(super) sent: Instant,
    pub(super) shared: Arc<Shared>,
    pub(super) done: Mutex<bool>,
}

impl Reply {
    pub(super) fn reply(&self, reply: zenoh::query::Reply) {
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        if *done {
            return;
        }
        *done = true;
        let key = &self.query.call.key;
        let timeout_ms = self.query.call.binding.timeout_ms;
        let result = match reply.result() {
            // zenoh ends a query that timed out with an error reply of its
            // own, "Timeout": that is no reply in time, not the server's.
            Err(e)
                if self.sent.elapsed() + NO_SERVER_MARGIN >= Duration::from_millis(timeout_ms)
                    && e.payload().try_to_string().is_ok_and(|t| t == "Timeout") =>
            {
                Err(format!("no reply from `{key}` within {timeout_ms} ms"))
            }
            Err(e) => Err(format!(
                "`{key}` replied with an error: {}",
                e.payload().try_to_string().unwrap_or_default()
            )),
            Ok(sample) => self.decode(&sample.payload().to_bytes()),
        };
        self.shared.complete(self.query.ticket, result, key);
    }

    pub(super) fn decode(&self, bytes: &[u8]) -> Result<Value, String> {
        let call = &self.query.call;
        let bad = |e: String| format!("the reply of `{}` does not decode: {e}", call.key);
        let mut values = call.binding.response.decode(bytes).map_err(bad)?;
        Ok(values.pop().unwrap_or_else(|| Value::zero(call.ret)))
    }
}

impl Drop for Reply {
    fn drop(&mut self) {
        let q = &self.query;
        let live = self
            .shared
            .outstanding
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .contains_key(&q.ticket);
        if !live || *self.done.get_mut().unwrap_or_else(|e| e.into_inner()) {
            return;
        }
        let b = &q.call.binding;
        let timeout = Duration::from_millis(b.timeout_ms);
        let no_server = self.sent.elapsed() + NO_SERVER_MARGIN < timeout;
        if no_server
            && Instant::now() + WAIT_RETRY <= q.wait_until
            && q.retry.send(Job::Retry(q.clone())).is_ok()
        {
            return;
        }
        let why = if !no_server {
            format!("no reply from `{}` within {} ms", q.call.key, b.timeout_ms)
        } else if b.wait_ms > 0 {
            format!(
                "the service `{}` is not available: no server appeared within {} ms",
                q.call.key, b.wait_ms
            )
        } else {
            format!(
                "the service `{}` is not available: no server answers it (`wait_ms` waits for one)",
                q.call.key
            )
        };
        self.shared.complete(q.ticket, Err(why), &q.call.key);
    }
}
