//! This session's entities in the ROS 2 graph: rmw_zenoh's liveliness
//! tokens, one per node, publisher, subscription, client and server.

use super::*;

/// This session's entities in the ROS 2 graph: one liveliness token each
/// (rmw_zenoh's discovery), numbered from 1 after the node's 0. Plain-zenoh
/// sessions declare none.
pub(super) struct Graph {
    pub(super) ros: bool,
    pub(super) zid: String,
    pub(super) next_id: u32,
    pub(super) tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Graph {
    pub(super) fn declare(
        &mut self,
        session: &zenoh::Session,
        binding: &Binding,
        kind: Entity,
        topic: Option<(&str, &str, &str, Qos)>,
    ) -> Result<[u8; 16], BridgeError> {
        if !self.ros {
            return Ok([0; 16]);
        }
        let id = if kind == Entity::Node {
            0
        } else {
            self.next_id
        };
        self.next_id += u32::from(kind != Entity::Node);
        let key = keys::liveliness(&binding.session, &self.zid, id, kind, topic);
        let t = session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| {
                BridgeError(format!(
                    "{}: cannot declare liveliness token `{key}`: {e}",
                    binding.file
                ))
            })?;
        self.tokens.push(t);
        Ok(keys::gid(&key))
    }

    /// [`Graph::declare`] of a client or server of `srv` named `name`.
    pub(super) fn service(
        &mut self,
        session: &zenoh::Session,
        binding: &Binding,
        kind: Entity,
        name: &str,
        srv: &crate::iface::SrvType,
    ) -> Result<[u8; 16], BridgeError> {
        let (ty, hash) = (dds_name(&srv.name), rihs::service_hash(srv));
        self.declare(
            session,
            binding,
            kind,
            Some((name, &ty, hash, Qos::DEFAULT)),
        )
    }

    /// [`Graph::declare`] of a publisher or subscription of `m` on the
    /// topic `name` with `qos`.
    pub(super) fn topic(
        &mut self,
        session: &zenoh::Session,
        binding: &Binding,
        kind: Entity,
        name: &str,
        m: &MsgType,
        qos: Qos,
    ) -> Result<[u8; 16], BridgeError> {
        let (ty, hash) = (dds_name(&m.name), rihs::message_hash(m));
        self.declare(session, binding, kind, Some((name, &ty, hash, qos)))
    }
}
