//! `--trace-mcap`: a run's trace as MCAP, one channel per record kind
//! (`/rpl/event`, `/rpl/rule`, …, JSON with a JSON Schema named
//! `rpl.trace.KIND`), each record at its tick's log time, so that it opens
//! in Foxglove beside the robot's own bags. `log(...)` lines go to
//! `/rpl/log` as `foxglove.Log` instead, so that they land in Foxglove's
//! Log panel. In the default build: the `mcap` crate alone, no zenoh.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

/// The writer of `--trace-mcap`.
pub type McapTrace = TraceWriter<BufWriter<std::fs::File>>;

/// Opens `--trace-mcap` at `path`, tick 0 at `base_ns` after the Unix epoch.
pub fn open(path: &Path, base_ns: u64, period_us: i64) -> Result<McapTrace, i32> {
    let f = super::create_output(path)?;
    TraceWriter::new(BufWriter::new(f), base_ns, period_us).map_err(|e| {
        eprintln!("error: cannot write `{}`: {e}", path.display());
        super::EXIT_USAGE
    })
}

/// Writes a run's trace records to MCAP as they come.
pub struct TraceWriter<W: Write + Seek> {
    /// `None` once finished. A writer dropped unfinished (after an error)
    /// is forgotten, not dropped: the `mcap` crate's drop finishes the
    /// file and panics when that fails (`--trace-mcap /dev/full`).
    w: Option<mcap::Writer<W>>,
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
            .compression(None)
            .create(w)
            .map_err(|e| e.to_string())?;
        Ok(TraceWriter {
            w: Some(w),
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
        let t = self
            .base_ns
            .saturating_add(tick.saturating_mul(self.period_ns));
        let is_log = kind == "call" && value.get("fn").and_then(|f| f.as_str()) == Some("log");
        let (channel_name, schema_name, schema) = if is_log {
            (
                "/rpl/log".to_owned(),
                "foxglove.Log".to_owned(),
                FOXGLOVE_LOG.to_owned(),
            )
        } else {
            (
                format!("/rpl/{kind}"),
                format!("rpl.trace.{kind}"),
                schema_of(&kind, &value),
            )
        };
        let Some(w) = self.w.as_mut() else {
            return Err("the trace was finished".into());
        };
        let channel = match self.channels.get(&channel_name) {
            Some(&c) => c,
            None => {
                let s = w
                    .add_schema(&schema_name, "jsonschema", schema.as_bytes())
                    .map_err(|e| e.to_string())?;
                let c = w
                    .add_channel(s, &channel_name, "json", &BTreeMap::new())
                    .map_err(|e| e.to_string())?;
                self.channels.insert(channel_name, c);
                c
            }
        };
        let log;
        let data = if is_log {
            log = foxglove_log(&value, t).to_string();
            log.as_bytes()
        } else {
            json.as_bytes()
        };
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, data)
            .map_err(|e| e.to_string())
    }

    /// Writes the summary and index and closes the file.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self) -> Result<(), String> {
        let Some(mut w) = self.w.take() else {
            return Ok(());
        };
        let r = w.finish().map(|_| ()).map_err(|e| e.to_string());
        if r.is_err() {
            std::mem::forget(w);
        }
        r
    }
}

impl<W: Write + Seek> Drop for TraceWriter<W> {
    fn drop(&mut self) {
        if let Some(w) = self.w.take() {
            std::mem::forget(w);
        }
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

/// Foxglove's `foxglove.Log` schema, for JSON messages.
const FOXGLOVE_LOG: &str = r#"{"title":"foxglove.Log","description":"A log message","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of log message"},"level":{"title":"foxglove.LogLevel","description":"Log level","oneOf":[{"title":"UNKNOWN","const":0},{"title":"DEBUG","const":1},{"title":"INFO","const":2},{"title":"WARNING","const":3},{"title":"ERROR","const":4},{"title":"FATAL","const":5}]},"message":{"type":"string","description":"Log message"},"name":{"type":"string","description":"Process or node name"},"file":{"type":"string","description":"Filename"},"line":{"type":"integer","minimum":0,"description":"Line number in the file"}}}"#;

/// A `log` record as a `foxglove.Log` message at `t_ns`, level INFO, named
/// for the behaviour (or rule handler) that logged it.
fn foxglove_log(record: &serde_json::Value, t_ns: u64) -> serde_json::Value {
    let message = record
        .get("args")
        .and_then(|a| a.get(0))
        .and_then(|m| m.as_str())
        .unwrap_or_default();
    let name = match (record.get("behaviour"), record.get("rule")) {
        (Some(b), _) => b.as_str().map(str::to_owned).unwrap_or_default(),
        (None, Some(r)) => format!("rule {r}"),
        _ => "rpl".to_owned(),
    };
    serde_json::json!({
        "timestamp": { "sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000 },
        "level": 2,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_reads_back_with_one_channel_per_kind_and_logs_as_foxglove_log() {
        let path = std::env::temp_dir().join(format!("rpl-mcap-unit-{}.mcap", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        let mut w = TraceWriter::new(std::io::BufWriter::new(f), 1_000_000_000, 10_000).unwrap();
        w.record(0, r#"{"tick":0,"kind":"event","event":"Go"}"#)
            .unwrap();
        w.record(3, r#"{"tick":3,"kind":"state","behaviour":"B"}"#)
            .unwrap();
        w.record(5, r#"{"tick":5,"kind":"event","event":"Go"}"#)
            .unwrap();
        assert!(w.record(6, "[1]").is_err());
        w.record(
            7,
            r#"{"tick":7,"kind":"call","behaviour":"Say","fn":"log","args":["hello"]}"#,
        )
        .unwrap();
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
        assert_eq!(got.len(), 4);
        assert_eq!(got[3].0, "/rpl/log");
        let log: serde_json::Value = serde_json::from_str(&got[3].2).unwrap();
        assert_eq!(
            log,
            serde_json::json!({"timestamp": {"sec": 1, "nsec": 70_000_000}, "level": 2, "message": "hello", "name": "Say", "file": "", "line": 0})
        );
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
