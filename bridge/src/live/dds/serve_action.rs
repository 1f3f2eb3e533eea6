//! Actions the program serves, over DDS: the goal book is
//! `live/action_server.rs`'s; here is its wire. The three services'
//! requests come on `rq/<action>/_action/<service>Request` (read by the
//! DDS thread, `Route::ActionRequest`) and their replies go on
//! `rr/…Reply` with the request header echoed; feedback and status go on
//! `rt/<action>/_action/feedback` and `…/status` (reliable, transient
//! local, depth 1).

use super::{dds_topic, srv_part, with_header, Raw, Writer};
use crate::binding::Binding;
use crate::iface::dds_name;
use crate::live::action::{fixed_types, STATUS_QOS};
use crate::live::action_server::{Asker, Server, ServerWire, Servers};
use crate::live::BridgeError;
use crate::qos::Qos;

/// The three services' leaves, in the order of [`Servers::request`].
pub(super) const SERVICES: [&str; 3] = ["send_goal", "cancel_goal", "get_result"];

struct DdsServerWire {
    /// Per server, the three services' reply writers.
    replies: Vec<[Writer; 3]>,
    /// Per server, the feedback and status writers.
    topics: Vec<[(String, Writer); 2]>,
}

impl ServerWire for DdsServerWire {
    fn reply(&self, i: usize, which: usize, asker: &Asker, payload: Vec<u8>) -> bool {
        let Asker::Dds(cid, seq) = asker else {
            return false;
        };
        self.replies[i][which]
            .write(Raw(with_header(&payload, *cid, *seq)), None)
            .is_ok()
    }

    fn refuse(&self, _: &Asker, _: &str) {
        // DDS has no error reply: the client times out.
    }

    fn publish(&self, i: usize, status: bool, payload: Vec<u8>) -> Result<(), String> {
        let (topic, w) = &self.topics[i][usize::from(status)];
        w.write(Raw(payload), None)
            .map_err(|e| format!("`{topic}`: {e:?}"))
    }
}

/// A served action's three request topics and types.
pub(super) type Requests = [(String, String); 3];

/// The served actions of `binding` over DDS, their writers made by
/// `writer(topic, type, qos)`; and per server the three request readers
/// to make, (topic, type).
pub(super) fn open(
    binding: &Binding,
    writer: &impl Fn(&str, &str, Qos) -> Result<Writer, BridgeError>,
) -> Result<(Servers, Vec<Requests>), BridgeError> {
    let s = &binding.session;
    let err = |e: String| BridgeError(format!("{}: {e}", binding.file));
    let (cancel, status) = fixed_types().map_err(err)?;
    let (mut list, mut replies, mut topics, mut requests) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for ab in &binding.action_servers {
        let t = &ab.ty;
        let name = |leaf: &str| format!("{}/_action/{leaf}", ab.action);
        let srvs = [&t.send_goal.name, &cancel.name, &t.get_result.name];
        // Service `k`'s reply writer, and its request topic and type.
        let service = |k: usize| -> Result<(Writer, (String, String)), BridgeError> {
            let leaf = name(SERVICES[k]);
            let topic = format!("{}Reply", dds_topic("rr", &s.namespace, &leaf));
            let w = writer(&topic, &srv_part(srvs[k], "Response"), Qos::DEFAULT)?;
            let rq = format!("{}Request", dds_topic("rq", &s.namespace, &leaf));
            Ok((w, (rq, srv_part(srvs[k], "Request"))))
        };
        let ((w0, r0), (w1, r1), (w2, r2)) = (service(0)?, service(1)?, service(2)?);
        let topic = |leaf: &str| dds_topic("rt", &s.namespace, &name(leaf));
        let (feedback, status_topic) = (topic("feedback"), topic("status"));
        topics.push([
            (
                feedback.clone(),
                writer(&feedback, &dds_name(&t.feedback_message.name), Qos::DEFAULT)?,
            ),
            (
                status_topic.clone(),
                writer(&status_topic, &dds_name(&status.name), STATUS_QOS)?,
            ),
        ]);
        replies.push([w0, w1, w2]);
        let keys = [r0.0.clone(), r1.0.clone(), r2.0.clone()];
        list.push(Server::new(ab, keys).map_err(err)?);
        requests.push([r0, r1, r2]);
    }
    let wire = DdsServerWire { replies, topics };
    Ok((Servers::new(list, Box::new(wire)), requests))
}
