//! Robot logs in and out, as MCAP (the ROS 2 bag format Foxglove reads).
//!
//! In: the messages of a bag on the binding's topics become sensor values
//! and events at their log times, for a run offline. Out: a run's trace as
//! JSON messages, one channel per record kind (`/rpl/event`,
//! `/rpl/state`, …), each with a JSON Schema, at the virtual time of their
//! tick, to open beside the robot's own logs.

use crate::binding::{Binding, Codec};
use crate::keys;
use rpl_vm::Input;
use std::collections::BTreeMap;

/// A bag read for a run.
#[derive(Debug, Default)]
pub struct Bag {
    /// The log time of the bag's first message, in ns since the Unix epoch.
    pub start_ns: u64,
    /// The log time of its last message.
    pub end_ns: u64,
    /// Inputs at their log times (ns since `start_ns`), in log-time order.
    pub inputs: Vec<(u64, Input)>,
    /// Messages on topics the binding does not map, by topic.
    pub unbound: BTreeMap<String, u64>,
    /// Messages on bound topics that did not decode: topic, log time (ns
    /// since `start_ns`) and why. They are skipped, counted here.
    pub bad: Vec<(String, u64, String)>,
}

/// What one bag topic feeds.
enum Target {
    Sensor(u32, Codec),
    Event(u32, Codec),
}

/// Reads the messages of `bytes` (an MCAP file) that `binding` maps.
///
/// # Errors
/// The file is not MCAP, or a bound topic's encoding is not the binding's.
pub fn read(bytes: &[u8], binding: &Binding) -> Result<Bag, String> {
    let ns = &binding.session.namespace;
    let mut targets: BTreeMap<String, Vec<Target>> = BTreeMap::new();
    for s in &binding.sensors {
        targets
            .entry(keys::qualify(ns, &s.topic))
            .or_default()
            .push(Target::Sensor(s.sensor, s.codec.clone()));
    }
    for e in &binding.events {
        targets
            .entry(keys::qualify(ns, &e.topic))
            .or_default()
            .push(Target::Event(e.event, e.codec.clone()));
    }
    let mut bag = Bag::default();
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("not an MCAP file: {e}"))?;
    let mut first = None;
    let mut messages = Vec::new();
    for m in stream {
        let m = m.map_err(|e| format!("a damaged MCAP file: {e}"))?;
        let t = m.log_time;
        first = Some(first.map_or(t, |f: u64| f.min(t)));
        bag.end_ns = bag.end_ns.max(t);
        let topic = m.channel.topic.clone();
        let topic = if topic.starts_with('/')
            || binding.session.protocol == crate::binding::Protocol::Zenoh
        {
            topic
        } else {
            format!("/{topic}")
        };
        match targets.get(&topic) {
            None => *bag.unbound.entry(topic).or_insert(0) += 1,
            Some(ts) => {
                let enc = m.channel.message_encoding.as_str();
                for target in ts {
                    let codec = match target {
                        Target::Sensor(_, c) | Target::Event(_, c) => c,
                    };
                    let expected = match codec {
                        Codec::Cdr(_) => "cdr",
                        Codec::Json(_) | Codec::Raw(_) => "json",
                    };
                    if enc != expected {
                        return Err(format!(
                            "topic `{topic}` is `{enc}` in the bag, the binding says {expected}"
                        ));
                    }
                    messages.push((t, topic.clone(), m.data.to_vec(), target_index(ts, target)));
                }
            }
        }
    }
    bag.start_ns = first.unwrap_or(0);
    bag.end_ns = bag.end_ns.max(bag.start_ns);
    // Log-time order; messages with the same time keep the file's order.
    messages.sort_by_key(|m| m.0);
    for (t, topic, data, i) in messages {
        let at = t - bag.start_ns;
        let target = &targets[&topic][i];
        let input = match target {
            Target::Sensor(s, c) => c
                .decode(&data)
                .and_then(|mut v| v.pop().ok_or_else(|| "no value".to_owned()))
                .map(|v| Input::Sensor(*s, v)),
            Target::Event(e, c) => c.decode(&data).map(|v| Input::Event(*e, v)),
        };
        match input {
            Ok(i) => bag.inputs.push((at, i)),
            Err(why) => bag.bad.push((topic, at, why)),
        }
    }
    Ok(bag)
}

fn target_index(ts: &[Target], t: &Target) -> usize {
    ts.iter().position(|x| std::ptr::eq(x, t)).unwrap_or(0)
}
