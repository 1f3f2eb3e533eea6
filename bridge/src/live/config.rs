//! The zenoh session's configuration and the publishers, subscribers and
//! codecs every bridge makes alike (`/clock`, `/rosout`).

use super::*;

/// The zenoh configuration of a binding's session: its mode and
/// endpoints, multicast scouting off unless the binding opts in.
///
/// # Errors
/// A setting zenoh refuses.
pub fn zenoh_config(b: &Binding) -> Result<zenoh::Config, BridgeError> {
    let s = &b.session;
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: String| {
        c.insert_json5(k, &v)
            .map_err(|e| BridgeError(format!("{}: zenoh refuses `{k}` = {v}: {e}", b.file)))
    };
    let mode = match s.mode {
        Mode::Peer => "peer",
        Mode::Client => "client",
    };
    set(&mut c, "mode", format!("{mode:?}"))?;
    set(
        &mut c,
        "connect/endpoints",
        serde_json::to_string(&s.connect).unwrap_or_default(),
    )?;
    // A peer listens on loopback only unless the binding names endpoints:
    // nothing is reachable from off the machine by default (spec/binding.md).
    let listen = match (s.mode, s.listen.is_empty()) {
        (Mode::Peer, true) => vec!["tcp/127.0.0.1:0".to_owned()],
        _ => s.listen.clone(),
    };
    set(
        &mut c,
        "listen/endpoints",
        serde_json::to_string(&listen).unwrap_or_default(),
    )?;
    set(&mut c, "scouting/multicast/enabled", s.scouting.to_string())?;
    // Transient-local publishers' caches keep samples by timestamp, as
    // rmw_zenoh's session configuration has them.
    set(&mut c, "timestamping/enabled", "true".into())?;
    Ok(c)
}

/// A publisher as rmw_zenoh declares one: zenoh-ext's advanced publisher,
/// best effort or reliable (a reliable keep-all one blocks rather than
/// drops when the network is congested), and for transient local a cache
/// of the last `depth` messages that late-joining subscribers query, with
/// publisher detection and, when reliable, sporadic heartbeats every
/// 500 ms so that subscribers recover missed samples
/// (`rmw_publisher_data.cpp`).
pub(super) fn advanced_publisher(
    session: &zenoh::Session,
    key: String,
    qos: Qos,
) -> zenoh_ext::AdvancedPublisherBuilder<'_, 'static, 'static> {
    use zenoh::qos::{CongestionControl, Reliability};
    use zenoh_ext::{AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};
    let mut p = session
        .declare_publisher(key)
        .reliability(if qos.reliable {
            Reliability::Reliable
        } else {
            Reliability::BestEffort
        })
        .congestion_control(if qos.reliable && qos.depth.is_none() {
            CongestionControl::Block
        } else {
            CongestionControl::Drop
        })
        .advanced();
    if qos.transient_local {
        p = p
            .cache(CacheConfig::default().max_samples(qos.history_depth()))
            .publisher_detection();
        if qos.reliable {
            p = p.sample_miss_detection(
                MissDetectionConfig::default().sporadic_heartbeat(Duration::from_millis(500)),
            );
        }
    }
    p
}

/// A subscriber as rmw_zenoh declares one: for transient local, it asks
/// every publisher, late joiners too, for its cached history (up to
/// `depth`), and when reliable recovers missed samples by heartbeat
/// (`rmw_subscription_data.cpp`).
pub(super) fn advanced_subscriber(
    session: &zenoh::Session,
    key: String,
    qos: Qos,
) -> zenoh_ext::AdvancedSubscriberBuilder<'_, 'static, 'static, zenoh::handlers::DefaultHandler> {
    use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig, RecoveryConfig};
    let mut b = session.declare_subscriber(key).advanced();
    if qos.transient_local {
        b = b
            .subscriber_detection()
            .query_timeout(Duration::from_secs(10))
            .history(
                HistoryConfig::default()
                    .detect_late_publishers()
                    .max_samples(qos.history_depth()),
            );
        if qos.reliable {
            b = b.recovery(RecoveryConfig::default().heartbeat());
        }
    }
    b
}

/// What takes each `/clock` reading (µs), saying whether it took it.
pub(super) type OnClock = Arc<dyn Fn(i64) -> bool + Send + Sync>;

/// rclcpp's clock subscription: best effort, keep last 1.
pub(super) const CLOCK_QOS: Qos = Qos {
    reliable: false,
    transient_local: false,
    depth: Some(1),
};

/// rcl's `/rosout` profile: reliable, transient local, depth 1000.
pub(super) const ROSOUT_QOS: Qos = Qos {
    reliable: true,
    transient_local: true,
    depth: Some(1000),
};

/// The CDR codec of built-in message `name`, its fields as `fields`.
pub(super) fn ros_codec(name: &str, fields: &[(&str, Type)]) -> Result<Codec, BridgeError> {
    let m = Store::new(Vec::new())
        .message(name)
        .map_err(|e| BridgeError(e.to_string()))?;
    let plan = Plan::new(&m, fields, &[]).map_err(BridgeError)?;
    Ok(Codec::Cdr(Arc::new(plan)))
}

/// `/rosout`'s `rcl_interfaces/msg/Log`: stamp, level, node name, text.
pub(super) fn rosout_codec() -> Result<Codec, BridgeError> {
    ros_codec(
        "rcl_interfaces/msg/Log",
        &[
            ("stamp", Type::Duration),
            ("level", Type::Int),
            ("name", Type::String),
            ("msg", Type::String),
        ],
    )
}

/// The values of a `/rosout` line: INFO, stamped `stamp_us` after the
/// Unix epoch.
pub(super) fn rosout_values(stamp_us: i64, node: &str, text: &str) -> [Value; 4] {
    [
        Value::Int(stamp_us),
        Value::Int(20),
        Value::from(node),
        Value::from(text),
    ]
}

/// One `/clock` message on `label`: handed to `on_clock`, or dropped,
/// counted and traced (it does not decode, or goes backwards).
pub(super) fn clock_reading(
    sh: &Shared,
    label: &str,
    codec: &Codec,
    payload: &[u8],
    on_clock: &(dyn Fn(i64) -> bool + Send + Sync),
) {
    match codec.decode(payload) {
        Ok(v) => match v.first() {
            Some(Value::Int(us)) if on_clock(*us) => {
                sh.counters.clock_messages.fetch_add(1, Relaxed);
            }
            _ => {
                sh.counters.bad_messages.fetch_add(1, Relaxed);
                sh.problem(
                    "message",
                    label,
                    "the clock went backwards (a simulator reset?): ticks never do, the reading is ignored".into(),
                );
            }
        },
        Err(e) => {
            sh.counters.bad_messages.fetch_add(1, Relaxed);
            sh.problem("message", label, e);
        }
    }
}
