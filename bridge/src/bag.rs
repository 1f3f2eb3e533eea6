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
use std::io::{Seek, Write};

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

/// Writes a run's trace records to MCAP as they come.
pub struct TraceWriter<W: Write + Seek> {
    w: mcap::Writer<W>,
    /// Channel by record kind.
    channels: BTreeMap<String, u16>,
    base_ns: u64,
    period_ns: u64,
    sequence: u32,
}

impl<W: Write + Seek> TraceWriter<W> {
    /// Starts a trace whose tick 0 is at `base_ns` (ns since the Unix
    /// epoch) with ticks of `period_us`.
    ///
    /// # Errors
    /// The writer's.
    pub fn new(w: W, base_ns: u64, period_us: i64) -> Result<Self, String> {
        let w = mcap::WriteOptions::new()
            .profile("")
            .create(w)
            .map_err(|e| e.to_string())?;
        Ok(TraceWriter {
            w,
            channels: BTreeMap::new(),
            base_ns,
            period_ns: period_us.max(1) as u64 * 1000,
            sequence: 0,
        })
    }

    /// Writes one trace record (its JSONL line) of `tick`.
    ///
    /// # Errors
    /// A record that is not a JSON object with a `kind`, or the writer's.
    pub fn record(&mut self, tick: u64, json: &str) -> Result<(), String> {
        let value: serde_json::Value = serde_json::from_str(json).map_err(|e| e.to_string())?;
        let kind = value
            .get("kind")
            .and_then(|k| k.as_str())
            .ok_or("a trace record without a kind")?
            .to_owned();
        let channel = match self.channels.get(&kind) {
            Some(&c) => c,
            None => {
                let schema = schema_of(&kind, &value);
                let s = self
                    .w
                    .add_schema(
                        &format!("rpl.trace.{kind}"),
                        "jsonschema",
                        schema.as_bytes(),
                    )
                    .map_err(|e| e.to_string())?;
                let c = self
                    .w
                    .add_channel(s, &format!("/rpl/{kind}"), "json", &BTreeMap::new())
                    .map_err(|e| e.to_string())?;
                self.channels.insert(kind, c);
                c
            }
        };
        let t = self
            .base_ns
            .saturating_add(tick.saturating_mul(self.period_ns));
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: t,
            publish_time: t,
        };
        self.w
            .write_to_known_channel(&header, json.as_bytes())
            .map_err(|e| e.to_string())
    }

    /// Writes the summary and index and closes the file.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self) -> Result<(), String> {
        self.w.finish().map(|_| ()).map_err(|e| e.to_string())
    }
}

/// A JSON Schema for records of `kind`, from the first one's fields: every
/// record of a kind has the same fields (spec/trace.md).
fn schema_of(kind: &str, first: &serde_json::Value) -> String {
    let mut props = serde_json::Map::new();
    if let Some(o) = first.as_object() {
        for (k, v) in o {
            let ty = match v {
                serde_json::Value::Bool(_) => "boolean",
                serde_json::Value::Number(n) if n.is_i64() || n.is_u64() => "integer",
                serde_json::Value::Number(_) => "number",
                serde_json::Value::String(_) => "string",
                serde_json::Value::Array(_) => "array",
                serde_json::Value::Object(_) => "object",
                serde_json::Value::Null => "null",
            };
            props.insert(k.clone(), serde_json::json!({ "type": ty }));
        }
    }
    serde_json::json!({
        "title": format!("rpl.trace.{kind}"),
        "type": "object",
        "properties": props,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_reads_back_with_one_channel_per_kind() {
        let path = std::env::temp_dir().join(format!("rpl-bag-unit-{}.mcap", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        let mut w = TraceWriter::new(std::io::BufWriter::new(f), 1_000_000_000, 10_000).unwrap();
        w.record(0, r#"{"tick":0,"kind":"event","event":"Go"}"#)
            .unwrap();
        w.record(3, r#"{"tick":3,"kind":"state","behaviour":"B"}"#)
            .unwrap();
        w.record(5, r#"{"tick":5,"kind":"event","event":"Go"}"#)
            .unwrap();
        assert!(w.record(6, "[1]").is_err());
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let got: Vec<(String, u64, String)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let schema = m.channel.schema.as_ref().unwrap();
                assert_eq!(schema.encoding, "jsonschema");
                (
                    m.channel.topic.clone(),
                    m.log_time,
                    String::from_utf8(m.data.to_vec()).unwrap(),
                )
            })
            .collect();
        assert_eq!(got.len(), 3);
        assert_eq!(got[0].0, "/rpl/event");
        assert_eq!(
            got[1],
            (
                "/rpl/state".into(),
                1_030_000_000,
                r#"{"tick":3,"kind":"state","behaviour":"B"}"#.into()
            )
        );
        assert_eq!(got[2].1, 1_050_000_000);
    }
}
