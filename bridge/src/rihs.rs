//! Type hashes, REP 2011 version 1 (`RIHS01_<sha256>`): the SHA-256 of a
//! type's description as JSON (names and field types; no constants, no
//! defaults), with every type it refers to, sorted by name. rmw_zenoh puts
//! the hash in every key expression, so a wrong hash means ROS 2 nodes
//! never see the topic. Tested against the hashes ROS 2 publishes and,
//! for every message of rosbags' Jazzy store, the ones rosbags computes.

use crate::iface::{ActionType, Arity, Base, MsgType, SrvType};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

/// REP 2011's offsets for arrays and sequences of a field type.
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;
/// The field type id of a nested type.
const NESTED: u8 = 1;
/// String type ids: `string`, `wstring`, and their bounded forms.
const STRING: u8 = 17;
const WSTRING: u8 = 18;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;

/// The hash of a message type (computed once).
pub fn message_hash(m: &MsgType) -> &str {
    m.hash.get_or_init(|| {
        let mut refs = BTreeMap::new();
        refs_of(m, &mut refs);
        hash(&describe(m), &refs)
    })
}

/// The hash of a service type (what rmw_zenoh puts in a service's key).
pub fn service_hash(s: &SrvType) -> &str {
    s.hash.get_or_init(|| {
        let mut refs = BTreeMap::new();
        let own = describe_srv(s, &mut refs);
        hash(&own, &refs)
    })
}

/// The hash of an action type.
pub fn action_hash(a: &ActionType) -> &str {
    a.hash.get_or_init(|| {
        let mut refs = BTreeMap::new();
        for m in [&a.goal, &a.result, &a.feedback, &a.feedback_message] {
            refs.insert(m.name.clone(), describe(m));
            refs_of(m, &mut refs);
        }
        for s in [&a.send_goal, &a.get_result] {
            let d = describe_srv(s, &mut refs);
            refs.insert(s.name.clone(), d);
        }
        let fields = [
            ("goal", &a.goal.name),
            ("result", &a.result.name),
            ("feedback", &a.feedback.name),
            ("send_goal_service", &a.send_goal.name),
            ("get_result_service", &a.get_result.name),
            ("feedback_message", &a.feedback_message.name),
        ]
        .iter()
        .map(|(n, t)| field_json(n, NESTED, 0, 0, t))
        .collect::<Vec<_>>()
        .join(", ");
        let own = format!(
            "{{\"type_name\": {}, \"fields\": [{fields}]}}",
            json_str(&a.name)
        );
        hash(&own, &refs)
    })
}

/// A service's own description; its three messages and theirs go in
/// `refs`.
fn describe_srv(s: &SrvType, refs: &mut BTreeMap<String, String>) -> String {
    let fields = [
        ("request_message", &s.request),
        ("response_message", &s.response),
        ("event_message", &s.event),
    ];
    for (_, m) in fields {
        refs.insert(m.name.clone(), describe(m));
        refs_of(m, refs);
    }
    let body = fields
        .iter()
        .map(|(name, m)| field_json(name, NESTED, 0, 0, &m.name))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "{{\"type_name\": {}, \"fields\": [{body}]}}",
        json_str(&s.name)
    )
}

fn hash(own: &str, refs: &BTreeMap<String, String>) -> String {
    let referenced = refs.values().cloned().collect::<Vec<_>>().join(", ");
    let text = format!(
        "{{\"type_description\": {own}, \"referenced_type_descriptions\": [{referenced}]}}"
    );
    let digest = Sha256::digest(text.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("RIHS01_{hex}")
}

fn field_json(
    name: &str,
    type_id: u8,
    capacity: u32,
    string_capacity: u32,
    nested: &str,
) -> String {
    format!(
        "{{\"name\": {}, \"type\": {{\"type_id\": {type_id}, \"capacity\": {capacity}, \"string_capacity\": {string_capacity}, \"nested_type_name\": {}}}}}",
        json_str(name),
        json_str(nested)
    )
}

fn json_str(s: &str) -> String {
    serde_json::Value::from(s).to_string()
}

/// A message's own description.
fn describe(m: &MsgType) -> String {
    let fields = m
        .fields
        .iter()
        .map(|f| {
            let (id, string_capacity, nested) = match &f.ty.base {
                Base::Prim(p) => (p.type_id(), 0, ""),
                Base::String {
                    wide: false,
                    bound: None,
                } => (STRING, 0, ""),
                Base::String {
                    wide: true,
                    bound: None,
                } => (WSTRING, 0, ""),
                Base::String {
                    wide: false,
                    bound: Some(n),
                } => (BOUNDED_STRING, *n, ""),
                Base::String {
                    wide: true,
                    bound: Some(n),
                } => (BOUNDED_WSTRING, *n, ""),
                Base::Msg(n) => (NESTED, 0, n.name.as_str()),
            };
            let (offset, capacity) = match f.ty.arity {
                Arity::One => (0, 0),
                Arity::Array(n) => (ARRAY, n),
                Arity::Bounded(n) => (BOUNDED_SEQUENCE, n),
                Arity::Seq => (UNBOUNDED_SEQUENCE, 0),
            };
            field_json(&f.name, id + offset, capacity, string_capacity, nested)
        })
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "{{\"type_name\": {}, \"fields\": [{fields}]}}",
        json_str(&m.name)
    )
}

fn refs_of(m: &MsgType, out: &mut BTreeMap<String, String>) {
    for f in &m.fields {
        if let Base::Msg(n) = &f.ty.base {
            if !out.contains_key(&n.name) {
                out.insert(n.name.clone(), describe(n));
                refs_of(n, out);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iface::Store;

    /// Hashes as ROS 2 (Jazzy) publishes them, seen in rmw_zenoh key
    /// expressions and generated type support of other projects. The
    /// types are the built-in definitions: no folder is searched.
    #[test]
    fn hashes_match_the_ones_ros2_publishes() {
        let known = [
            (
                "std_msgs/msg/Bool",
                "feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
            ),
            (
                "std_msgs/msg/Int64",
                "8cd1048c2f186b6bd9a92472dc1ce51723c0833a221e2b7aecfff111774f4b49",
            ),
            (
                "std_msgs/msg/Float64",
                "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
            ),
            (
                "std_msgs/msg/String",
                "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
            ),
            (
                "geometry_msgs/msg/Twist",
                "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
            ),
            (
                "geometry_msgs/msg/Point",
                "6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
            ),
            (
                "geometry_msgs/msg/Pose2D",
                "d68efa5b46e70f7b16ca23085474fdac5a44b638783ec42f661da64da4724ccc",
            ),
        ];
        let mut s = Store::new(Vec::new());
        for (name, h) in known {
            let m = s.message(name).unwrap();
            assert_eq!(message_hash(&m), format!("RIHS01_{h}"), "{name}");
        }
    }

    /// Services hash their `_Event` with `ServiceEventInfo`, whose
    /// `char[16] client_gid` ROS 2 hashes as `uint8` (rosidl turns a .msg
    /// `char` into IDL `uint8`): these two hashes settle it.
    #[test]
    fn service_hashes_match_the_ones_ros2_publishes() {
        let mut s = Store::new(Vec::new());
        assert_eq!(
            service_hash(&s.service("std_srvs/srv/Trigger").unwrap()),
            "RIHS01_eeff2cd6fa5ad9d27cdf4dec64818317839b62f212a91e6b5304b634b2062c5f"
        );
        assert_eq!(
            service_hash(&s.service("std_srvs/srv/SetBool").unwrap()),
            "RIHS01_abe9e4bb6b41b40e6789712c00ec8871923e089af3f667a79992a428cff2da0a"
        );
    }

    /// example_interfaces/action/Fibonacci, its SendGoal and GetResult
    /// services, against the type_hashes of the rosidl-generated type
    /// description that Jazzy ships (`share/example_interfaces/action/
    /// Fibonacci.json`), the hashes rmw_zenoh keys an action's services by.
    #[test]
    fn action_hashes_match_the_ones_ros2_publishes() {
        let d = crate::iface::test_tree(&[(
            "example_interfaces/action/Fibonacci.action",
            "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n",
        )]);
        let mut s = Store::new(vec![d]);
        let a = s.action("example_interfaces/action/Fibonacci").unwrap();
        assert_eq!(
            action_hash(&a),
            "RIHS01_9508051da1ea4658de144b09bd0690ff3de52104683d847aed764d2915906f51"
        );
        assert_eq!(
            service_hash(&a.send_goal),
            "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557"
        );
        assert_eq!(
            service_hash(&a.get_result),
            "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57"
        );
    }
}
