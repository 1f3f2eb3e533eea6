//! Type hashes, REP 2011 version 1 (`RIHS01_<sha256>`): the SHA-256 of a
//! type's description as JSON, with the types it refers to sorted by name.
//! rmw_zenoh puts the hash in every key expression, so a wrong hash means
//! ROS 2 nodes never see the topic. Tested against hashes ROS 2 publishes.

use crate::msg::{Field, Msg, Srv};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

/// REP 2011's offsets for arrays and sequences of a field type.
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
/// The field type id of a nested message.
const NESTED: u8 = 1;

/// The hash of a message type.
pub fn message_hash(m: &Msg) -> String {
    let mut refs = BTreeMap::new();
    m.refs(&mut refs);
    hash(&m.describe_fields(m.name), &refs)
}

/// The hash of a service type (what rmw_zenoh puts in a service's key).
pub fn service_hash(s: &Srv) -> String {
    let fields = [
        ("request_message", s.request),
        ("response_message", s.response),
        ("event_message", s.event),
    ];
    let mut refs = BTreeMap::new();
    for (_, m) in fields {
        refs.insert(m.name, m.describe_fields(m.name));
        m.refs(&mut refs);
    }
    let body = fields
        .iter()
        .map(|(name, m)| field_json(name, NESTED, 0, m.name))
        .collect::<Vec<_>>()
        .join(", ");
    let own = format!(
        "{{\"type_name\": {}, \"fields\": [{body}]}}",
        json_str(s.name)
    );
    hash(&own, &refs)
}

fn hash(own: &str, refs: &BTreeMap<&'static str, String>) -> String {
    let referenced = refs.values().cloned().collect::<Vec<_>>().join(", ");
    let text = format!(
        "{{\"type_description\": {own}, \"referenced_type_descriptions\": [{referenced}]}}"
    );
    let digest = Sha256::digest(text.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("RIHS01_{hex}")
}

fn field_json(name: &str, type_id: u8, capacity: u32, nested: &str) -> String {
    format!(
        "{{\"name\": {}, \"type\": {{\"type_id\": {type_id}, \"capacity\": {capacity}, \"string_capacity\": 0, \"nested_type_name\": {}}}}}",
        json_str(name),
        json_str(nested)
    )
}

fn json_str(s: &str) -> String {
    serde_json::Value::from(s).to_string()
}

impl Msg {
    fn describe_fields(&self, name: &str) -> String {
        let fields = self
            .fields
            .iter()
            .map(|(n, f)| match f {
                Field::Prim(p) => field_json(n, p.type_id(), 0, ""),
                Field::Array(p, len) => field_json(n, p.type_id() + ARRAY, *len, ""),
                Field::Nested(m) => field_json(n, NESTED, 0, m.name),
                Field::Bounded(m, cap) => field_json(n, NESTED + BOUNDED_SEQUENCE, *cap, m.name),
            })
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "{{\"type_name\": {}, \"fields\": [{fields}]}}",
            json_str(name)
        )
    }

    fn refs(&self, out: &mut BTreeMap<&'static str, String>) {
        for (_, f) in self.fields {
            if let Field::Nested(m) | Field::Bounded(m, _) = f {
                if !out.contains_key(m.name) {
                    out.insert(m.name, m.describe_fields(m.name));
                    m.refs(out);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::*;

    /// Hashes as ROS 2 (Jazzy) publishes them, seen in rmw_zenoh key
    /// expressions and generated type support of other projects.
    #[test]
    fn hashes_match_the_ones_ros2_publishes() {
        let known = [
            (
                &BOOL,
                "feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
            ),
            (
                &INT64,
                "8cd1048c2f186b6bd9a92472dc1ce51723c0833a221e2b7aecfff111774f4b49",
            ),
            (
                &FLOAT64,
                "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
            ),
            (
                &STRING,
                "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
            ),
            (
                &TWIST,
                "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
            ),
            (
                &POINT,
                "6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
            ),
            (
                &POSE2D,
                "d68efa5b46e70f7b16ca23085474fdac5a44b638783ec42f661da64da4724ccc",
            ),
        ];
        for (m, h) in known {
            assert_eq!(message_hash(m), format!("RIHS01_{h}"), "{}", m.name);
        }
    }
}

#[cfg(test)]
mod service_tests {
    use super::*;
    use crate::msg::*;

    #[test]
    fn service_hashes_match_the_ones_ros2_publishes() {
        assert_eq!(
            service_hash(&TRIGGER),
            "RIHS01_eeff2cd6fa5ad9d27cdf4dec64818317839b62f212a91e6b5304b634b2062c5f"
        );
        assert_eq!(
            service_hash(&SET_BOOL),
            "RIHS01_abe9e4bb6b41b40e6789712c00ec8871923e089af3f667a79992a428cff2da0a"
        );
    }
}
