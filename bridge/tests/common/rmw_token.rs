//! rmw_zenoh's liveliness-token parser, ported to Rust for the tests:
//! `Entity::make(const std::string & keyexpr)` and `keyexpr_to_qos` in
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp` of ros2/rmw_zenoh at
//! commit 3411fdec149fe0c932f24d4d79ef908eb81d7482, written from that
//! source (the same checks, in the same order, with its error wording).
//! A token this refuses is one a ROS 2 node's graph cache would log and
//! drop.

/// What the parser keeps of a token.
#[derive(Debug, PartialEq, Eq)]
pub struct Entity {
    pub domain: u64,
    pub kind: String,
    pub namespace: String,
    pub node: String,
    /// (name, type, hash) for every entity but a node.
    pub topic: Option<(String, String, String)>,
    /// (reliability, durability, history, depth) after the defaults.
    pub qos: Option<(u64, u64, u64, u64)>,
}

const ENTITIES: [&str; 5] = ["NN", "MP", "MS", "SS", "SC"];
// KEYEXPR_INDEX_MIN (NodeName) + 1 and KEYEXPR_INDEX_MAX (TopicQoS) + 1.
const MIN_PARTS: usize = 9;
const MAX_PARTS: usize = 13;

fn demangle(s: &str) -> String {
    s.replace('%', "/")
}

/// `str_to_size_t`: empty is the default, else the whole string must be
/// a number.
fn size(s: &str, default: u64) -> Result<u64, String> {
    if s.is_empty() {
        return Ok(default);
    }
    s.parse::<u64>().map_err(|_| {
        if s.chars().next().is_some_and(|c| c.is_ascii_digit()) {
            "non-numeric values".to_owned()
        } else {
            "no valid numbers available".to_owned()
        }
    })
}

/// `keyexpr_to_qos`, with rmw_zenoh's defaults (`qos.cpp`): keep last,
/// depth 42, reliable, volatile, automatic liveliness.
fn qos(k: &str) -> Result<(u64, u64, u64, u64), String> {
    let parts: Vec<&str> = k.split(':').collect();
    if parts.len() < 6 {
        return Err("qos: fewer than 6 parts".into());
    }
    let history: Vec<&str> = parts[2].split(',').collect();
    let deadline: Vec<&str> = parts[3].split(',').collect();
    let lifespan: Vec<&str> = parts[4].split(',').collect();
    let liveliness: Vec<&str> = parts[5].split(',').collect();
    if history.len() < 2 || deadline.len() < 2 || lifespan.len() < 2 || liveliness.len() < 3 {
        return Err("qos: a policy with too few components".into());
    }
    let pick = |s: &str, allowed: &[u64], default: u64| -> Result<u64, String> {
        if s.is_empty() {
            return Ok(default);
        }
        s.parse::<u64>()
            .ok()
            .filter(|v| allowed.contains(v))
            .ok_or_else(|| format!("Error setting QoS values from strings: {s}"))
    };
    let h = pick(history[0], &[0, 1, 2, 3], 1)?;
    let r = pick(parts[0], &[0, 1, 2, 3], 1)?;
    let d = pick(parts[1], &[0, 1, 2, 3], 2)?;
    pick(liveliness[0], &[0, 1, 3, 4, 5], 1)?;
    let depth = size(history[1], 42)?;
    for s in [
        deadline[0],
        deadline[1],
        lifespan[0],
        lifespan[1],
        liveliness[1],
        liveliness[2],
    ] {
        size(s, 0)?;
    }
    Ok((r, d, h, depth))
}

/// `Entity::make(const std::string & keyexpr)`.
pub fn parse(keyexpr: &str) -> Result<Entity, String> {
    let parts: Vec<&str> = keyexpr.split('/').collect();
    if parts.len() < MIN_PARTS {
        return Err(format!(
            "Received invalid liveliness token with {}/{MIN_PARTS} parts: {keyexpr}",
            parts.len()
        ));
    }
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!(
            "Received invalid liveliness token with empty parts: {keyexpr}"
        ));
    }
    if parts[0] != "@ros2_lv" {
        return Err("Received liveliness token with invalid admin space.".into());
    }
    if !ENTITIES.contains(&parts[5]) {
        return Err(format!(
            "Received liveliness token with invalid entity {}.",
            parts[5]
        ));
    }
    let domain = parts[1]
        .parse::<u64>()
        .map_err(|_| "stoul: the domain is not a number".to_owned())?;
    let mut e = Entity {
        domain,
        kind: parts[5].to_owned(),
        namespace: demangle(parts[7]),
        node: demangle(parts[8]),
        topic: None,
        qos: None,
    };
    if parts[5] != "NN" {
        if parts.len() < MAX_PARTS {
            return Err(
                "Received liveliness token for non-node entity without required parameters.".into(),
            );
        }
        e.qos =
            Some(qos(parts[12]).map_err(|m| {
                format!("Received liveliness token with invalid qos keyexpr ({m})")
            })?);
        e.topic = Some((demangle(parts[9]), demangle(parts[10]), demangle(parts[11])));
    }
    Ok(e)
}

#[test]
fn the_port_refuses_what_rmw_zenoh_refuses() {
    assert!(parse("@ros2_lv/0/z/0/0/NN/%/%/n").is_ok());
    assert!(parse("@ros2_lv/0/z/0/0/NN/%/%").is_err(), "too few parts");
    assert!(parse("@ros2_lv/0/z/0/1/XX/%/%/n").is_err(), "entity");
    assert!(
        parse("@ros2_lv/0/z/0/1/MP/%/%/n/%t/ty/h").is_err(),
        "no QoS"
    );
    assert!(
        parse("@ros2_lv/0/z/0/1/MP/%/%/n/%t/ty/h/1:2:1,10:,:,").is_err(),
        "short QoS"
    );
    assert!(
        parse("@ros2_lv/0/z/0/1/MP/%/%/n/%t/ty/h/7::,10:,:,:,,").is_err(),
        "reliability 7"
    );
    assert!(
        parse("@ros2_lv/0/z/0/1/MP/%/%/n/%t/ty/h/::,1x:,:,:,,").is_err(),
        "depth"
    );
    assert_eq!(
        parse("@ros2_lv/0/z/0/1/MP/%/%/n/%t/ty/h/2:1:,5:,:,:,,")
            .unwrap()
            .qos,
        Some((2, 1, 1, 5))
    );
}
