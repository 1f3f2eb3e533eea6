//! Robot logs in and out, as MCAP (the ROS 2 bag format Foxglove reads).
//!
//! In: the messages of a bag on the binding's topics become sensor values
//! and events at their log times, for a run offline. Out: a run's trace as
//! JSON messages, one channel per record kind (`/rpl/event`,
//! `/rpl/state`, …), each with a JSON Schema, at the virtual time of their
//! tick, to open beside the robot's own logs.

use crate::binding::Binding;
use crate::codec::Codec;
use crate::keys;
use rpl_bytecode::ids::{EventId, SensorId};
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
    Sensor(SensorId, Codec),
    Event(EventId, Codec),
}

/// A chunk may unpack to this many bytes at most, and a bag's chunks to
/// [`MAX_UNPACKED`] together: the `mcap` crate sizes its buffer from the
/// chunk's declared size, so a damaged bag declaring 2^40 bytes aborted
/// the run. Real bags write chunks of a few MiB.
pub const MAX_CHUNK: u64 = 256 << 20;
/// All of a bag's chunks, unpacked.
pub const MAX_UNPACKED: u64 = 8 << 30;

/// Walks the bag's records without unpacking anything and refuses a chunk
/// whose declared size passes the limits.
fn check_chunks(bytes: &[u8]) -> Result<(), String> {
    let reader =
        mcap::read::LinearReader::new(bytes).map_err(|e| format!("not an MCAP file: {e}"))?;
    let mut total = 0u64;
    for r in reader {
        if let mcap::records::Record::Chunk { header, .. } =
            r.map_err(|e| format!("a damaged MCAP file: {e}"))?
        {
            let n = header.uncompressed_size;
            total = total.saturating_add(n);
            if n > MAX_CHUNK || total > MAX_UNPACKED {
                return Err(format!(
                    "a damaged MCAP file: a chunk declares {n} unpacked bytes (limits: {MAX_CHUNK} a chunk, {MAX_UNPACKED} a bag)"
                ));
            }
        }
    }
    Ok(())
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
    check_chunks(bytes)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A bag with one zstd chunk, its declared unpacked size patched to
    /// `size` if given.
    fn bag_declaring(size: Option<u64>) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .compression(Some(mcap::Compression::Zstd))
                .create(&mut out)
                .unwrap();
            let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 1,
                log_time: 1,
                publish_time: 1,
            };
            w.write_to_known_channel(&header, b"1").unwrap();
            w.finish().unwrap();
        }
        let mut b = out.into_inner();
        let Some(size) = size else { return b };
        // Records after the 8-byte magic: opcode, u64 length, body. A
        // chunk (0x06) body starts with two times, then the size.
        let mut at = 8;
        while at + 9 <= b.len() {
            let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
            if b[at] == 0x06 {
                b[at + 9 + 16..at + 9 + 24].copy_from_slice(&size.to_le_bytes());
                break;
            }
            at += 9 + len;
        }
        b
    }

    #[test]
    fn chunks_declaring_absurd_sizes_are_refused_before_unpacking() {
        assert_eq!(check_chunks(&bag_declaring(None)), Ok(()));
        let e = check_chunks(&bag_declaring(Some(1 << 40))).unwrap_err();
        assert!(e.contains("declares 1099511627776 unpacked bytes"), "{e}");
    }
}
