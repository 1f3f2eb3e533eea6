//! Names on the wire: rmw_zenoh's key expressions and liveliness tokens
//! (from its design document and sources; see `docs/ros2.md` for what was
//! checked against an independent implementation), and plain keys.

use crate::binding::{Protocol, Session};
use crate::iface::{dds_name, MsgType, SrvType};
use crate::qos::Qos;
use crate::rihs;

/// A fully qualified ROS name: `topic` if absolute, else under the
/// namespace (`/robot1` + `battery` → `/robot1/battery`).
pub fn qualify(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_owned()
    } else {
        format!("{namespace}/{topic}")
    }
}

/// The data key of a topic of type `m`:
/// `<domain>/<topic>/<dds type>/<hash>` for ROS 2, the topic as written
/// for plain zenoh.
pub fn topic_key(s: &Session, topic: &str, m: Option<&MsgType>) -> String {
    match (s.protocol, m) {
        (Protocol::Ros2, Some(m)) => format!(
            "{}/{}/{}/{}",
            s.domain,
            qualify(&s.namespace, topic).trim_matches('/'),
            dds_name(&m.name),
            rihs::message_hash(m)
        ),
        _ => topic.to_owned(),
    }
}

/// The key of a service: as a topic, with the service type and its hash.
pub fn service_key(s: &Session, service: &str, srv: Option<&SrvType>) -> String {
    match (s.protocol, srv) {
        (Protocol::Ros2, Some(t)) => format!(
            "{}/{}/{}/{}",
            s.domain,
            qualify(&s.namespace, service).trim_matches('/'),
            dds_name(&t.name),
            rihs::service_hash(t)
        ),
        _ => service.to_owned(),
    }
}

/// Liveliness names cannot hold `/`: rmw_zenoh writes it as `%`, and an
/// empty name as `%` alone.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".into()
    } else {
        name.replace('/', "%")
    }
}

/// The kind of a graph entity, as a liveliness token spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entity {
    /// `NN`, the node.
    Node,
    /// `MP`, a publisher.
    Publisher,
    /// `MS`, a subscription.
    Subscription,
    /// `SC`, a service client.
    Client,
    /// `SS`, a service server.
    Server,
}

impl Entity {
    fn code(self) -> &'static str {
        match self {
            Entity::Node => "NN",
            Entity::Publisher => "MP",
            Entity::Subscription => "MS",
            Entity::Client => "SC",
            Entity::Server => "SS",
        }
    }
}

/// A liveliness token, `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/
/// <kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`.
/// `topic` is (fully qualified name, DDS type name, type hash, QoS).
pub fn liveliness(
    s: &Session,
    zid: &str,
    id: u32,
    kind: Entity,
    topic: Option<(&str, &str, &str, Qos)>,
) -> String {
    let mut key = format!(
        "@ros2_lv/{}/{zid}/0/{id}/{}/%/{}/{}",
        s.domain,
        kind.code(),
        mangle(&s.namespace),
        mangle(&s.node)
    );
    if let Some((name, ty, hash, qos)) = topic {
        key.push_str(&format!("/{}/{ty}/{hash}/{}", mangle(name), qos.token()));
    }
    key
}

/// An entity's gid, as rmw_zenoh derives it (`liveliness_utils.cpp`,
/// `Entity::Entity`): XXH3-128 of its liveliness key, the low 64 bits then
/// the high 64, each little endian. It is the `source_gid` of the entity's
/// attachments, so that a ROS node tells RPL's publishers apart.
pub fn gid(liveliness_key: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(liveliness_key.as_bytes());
    let mut g = [0u8; 16];
    g[..8].copy_from_slice(&(h as u64).to_le_bytes());
    g[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iface::Store;

    fn ros(ns: &str) -> Session {
        Session {
            namespace: ns.into(),
            ..Session::default()
        }
    }

    #[test]
    fn keys_follow_rmw_zenoh() {
        let mut store = Store::new(Vec::new());
        let string = store.message("std_msgs/msg/String").unwrap();
        let trigger = store.service("std_srvs/srv/Trigger").unwrap();
        let (string, trigger) = (&*string, &*trigger);
        assert_eq!(
            topic_key(&ros(""), "/chatter", Some(string)),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert!(topic_key(&ros("/robot1"), "chatter", Some(string))
            .starts_with("0/robot1/chatter/std_msgs"));
        assert!(topic_key(&ros("/robot1"), "/chatter", Some(string)).starts_with("0/chatter/"));
        assert!(service_key(&ros(""), "dock", Some(trigger))
            .starts_with("0/dock/std_srvs::srv::dds_::Trigger_/RIHS01_eeff2cd6"));
        let plain = Session {
            protocol: Protocol::Zenoh,
            ..Session::default()
        };
        assert_eq!(
            topic_key(&plain, "robot/battery", Some(string)),
            "robot/battery"
        );
    }

    #[test]
    fn liveliness_tokens_mangle_names() {
        assert_eq!(
            liveliness(&ros(""), "abc", 0, Entity::Node, None),
            "@ros2_lv/0/abc/0/0/NN/%/%/rpl"
        );
        let t = liveliness(
            &ros("/r1"),
            "abc",
            3,
            Entity::Subscription,
            Some((
                "/r1/battery",
                "std_msgs::msg::dds_::Float64_",
                "RIHS01_x",
                Qos::DEFAULT,
            )),
        );
        assert_eq!(t, "@ros2_lv/0/abc/0/3/MS/%/%r1/rpl/%r1%battery/std_msgs::msg::dds_::Float64_/RIHS01_x/::,10:,:,:,,");
    }

    #[test]
    fn gids_are_xxh3_128_of_the_token_low_half_first() {
        // XXH3-128 of "" is 99aa06d3014798d8 6001c324468d497f (xxHash's
        // reference vector): low64 = 6001c324468d497f.
        assert_eq!(
            gid(""),
            [
                0x7f, 0x49, 0x8d, 0x46, 0x24, 0xc3, 0x01, 0x60, 0xd8, 0x98, 0x47, 0x01, 0xd3, 0x06,
                0xaa, 0x99
            ]
        );
        let a = liveliness(
            &ros(""),
            "abc",
            1,
            Entity::Publisher,
            Some(("/a", "t", "h", Qos::DEFAULT)),
        );
        let b = liveliness(
            &ros(""),
            "abc",
            2,
            Entity::Publisher,
            Some(("/a", "t", "h", Qos::DEFAULT)),
        );
        assert_ne!(gid(&a), gid(&b), "one gid per entity");
    }
}
