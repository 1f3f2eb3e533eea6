//! CDR (XCDR1, little endian), as ROS 2 puts messages on the wire: a
//! 4-byte encapsulation header, then each field aligned to its own size,
//! counted from the end of the header; a string is a `u32` length that
//! counts its terminating NUL, then the bytes. Decoding checks everything
//! and says where it went wrong.

use crate::msg::{Msg, Prim};
use rpl_bytecode::Value;
use std::fmt;

/// The encapsulation header: CDR, little endian, no options.
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a payload did not decode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CdrError {
    /// The byte offset in the payload.
    pub offset: usize,
    /// What was wrong there.
    pub message: String,
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CDR byte {}: {}", self.offset, self.message)
    }
}

/// The largest string the bridge decodes, so that a hostile length cannot
/// make it allocate.
pub const MAX_STRING: usize = 1 << 20;

/// Encodes `values`, one per leaf of `msg` in [`Msg::leaves`] order.
/// Values of the wrong kind encode as the field's zero.
pub fn encode(msg: &Msg, values: &[Value]) -> Vec<u8> {
    let mut out = HEADER_LE.to_vec();
    for (leaf, v) in msg.leaves().iter().zip(values) {
        let body = out.len() - 4;
        let pad = |out: &mut Vec<u8>, a: usize| {
            let n = (a - body % a) % a;
            out.extend(std::iter::repeat_n(0, n));
        };
        let int = match v {
            Value::Int(i) => *i,
            _ => 0,
        };
        match leaf.prim {
            Prim::Bool => out.push(u8::from(int != 0)),
            Prim::UInt8 => out.push(int as u8),
            Prim::Int32 => {
                pad(&mut out, 4);
                out.extend((int as i32).to_le_bytes());
            }
            Prim::UInt32 => {
                pad(&mut out, 4);
                out.extend((int as u32).to_le_bytes());
            }
            Prim::Int64 => {
                pad(&mut out, 8);
                out.extend(int.to_le_bytes());
            }
            Prim::Float64 => {
                pad(&mut out, 8);
                let x = match v {
                    Value::Float(x) => *x,
                    _ => 0.0,
                };
                out.extend(x.to_le_bytes());
            }
            Prim::String => {
                pad(&mut out, 4);
                let s = match v {
                    Value::Str(s) => s.as_str(),
                    _ => "",
                };
                out.extend((s.len() as u32 + 1).to_le_bytes());
                out.extend(s.as_bytes());
                out.push(0);
            }
        }
    }
    out
}

/// Decodes a payload of `msg` into one value per leaf.
///
/// # Errors
/// A header that is not CDR, a payload cut short, a bool that is not 0 or
/// 1, a string without its NUL, not UTF-8 or over [`MAX_STRING`].
pub fn decode(msg: &Msg, payload: &[u8]) -> Result<Vec<Value>, CdrError> {
    let err = |offset: usize, m: &str| CdrError {
        offset,
        message: m.to_owned(),
    };
    let Some(header) = payload.get(..4) else {
        return Err(err(0, "shorter than the 4-byte encapsulation header"));
    };
    let le = match header[..2] {
        [0x00, 0x01] => true,
        [0x00, 0x00] => false,
        _ => {
            return Err(err(
                0,
                &format!(
                    "encapsulation {:02x}{:02x} is not plain CDR (00 00 or 00 01)",
                    header[0], header[1]
                ),
            ))
        }
    };
    let mut r = Reader {
        body: &payload[4..],
        at: 0,
        le,
    };
    let mut values = Vec::new();
    for leaf in msg.leaves() {
        let start = r.at + 4;
        let bad = |m: String| err(start, &format!("`{}`: {m}", leaf.path));
        let v = match leaf.prim {
            Prim::Bool => match r.take::<1>()?[0] {
                0 => Value::Int(0),
                1 => Value::Int(1),
                b => return Err(bad(format!("bool byte {b}"))),
            },
            Prim::UInt8 => Value::Int(i64::from(r.take::<1>()?[0])),
            Prim::Int32 => Value::Int(i64::from(r.u32()? as i32)),
            Prim::UInt32 => Value::Int(i64::from(r.u32()?)),
            Prim::Int64 => Value::Int(r.u64()? as i64),
            Prim::Float64 => Value::Float(f64::from_bits(r.u64()?)),
            Prim::String => {
                let n = r.u32()? as usize;
                if n == 0 || n > MAX_STRING + 1 {
                    return Err(bad(format!("string length {n}")));
                }
                let bytes = r.bytes(n)?;
                let (text, nul) = bytes.split_at(n - 1);
                if nul != [0] {
                    return Err(bad("string without its NUL".into()));
                }
                let s = std::str::from_utf8(text).map_err(|_| bad("string is not UTF-8".into()))?;
                Value::from(s)
            }
        };
        values.push(v);
    }
    Ok(values)
}

/// Reads aligned primitives from a body; offsets in errors count the header.
struct Reader<'a> {
    body: &'a [u8],
    at: usize,
    le: bool,
}

impl Reader<'_> {
    fn bytes(&mut self, n: usize) -> Result<&[u8], CdrError> {
        let bytes = self
            .body
            .get(self.at..self.at + n)
            .ok_or_else(|| CdrError {
                offset: self.at + 4,
                message: format!("cut short: {n} more bytes expected"),
            })?;
        self.at += n;
        Ok(bytes)
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        self.at += (N - self.at % N) % N;
        let b = self.bytes(N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32, CdrError> {
        let b = self.take::<4>()?;
        Ok(if self.le {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn u64(&mut self) -> Result<u64, CdrError> {
        let b = self.take::<8>()?;
        Ok(if self.le {
            u64::from_le_bytes(b)
        } else {
            u64::from_be_bytes(b)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::*;
    use proptest::prelude::*;

    #[test]
    fn layouts_are_the_ones_ros2_writes() {
        // std_msgs/String "hi": header, length 3 (with the NUL), bytes.
        assert_eq!(
            encode(&STRING, &[Value::from("hi")]),
            [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]
        );
        // Bool then nothing: one byte.
        assert_eq!(encode(&BOOL, &[Value::Int(1)]), [0, 1, 0, 0, 1]);
        // Twist: six doubles, 48 bytes after the header.
        let v: Vec<Value> = (0..6).map(|i| Value::Float(f64::from(i))).collect();
        let bytes = encode(&TWIST, &v);
        assert_eq!(bytes.len(), 52);
        assert_eq!(&bytes[4 + 40..], &5.0f64.to_le_bytes());
        // Trigger's response: bool, then a string aligned to 4.
        let r = encode(SET_BOOL.response, &[Value::Int(1), Value::from("ok")]);
        assert_eq!(r, [0, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0]);
    }

    #[test]
    fn bad_payloads_say_where() {
        assert_eq!(decode(&FLOAT64, &[0, 1]).unwrap_err().offset, 0);
        let e = decode(&FLOAT64, &[0, 1, 0, 0, 1, 2, 3]).unwrap_err();
        assert!(e.message.contains("cut short"), "{e}");
        let e = decode(&BOOL, &[0, 1, 0, 0, 7]).unwrap_err();
        assert!(e.to_string().contains("bool byte 7"), "{e}");
        let e = decode(&STRING, &[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap_err();
        assert!(e.message.contains("NUL"), "{e}");
        let e = decode(&STRING, &[0, 1, 0, 0, 255, 255, 255, 255]).unwrap_err();
        assert!(e.message.contains("length"), "{e}");
        let e = decode(&STRING, &[0x00, 0x07, 0, 0]).unwrap_err();
        assert!(e.message.contains("encapsulation"), "{e}");
    }

    #[test]
    fn big_endian_payloads_decode_too() {
        let mut b = vec![0, 0, 0, 0];
        b.extend(42i64.to_be_bytes());
        assert_eq!(decode(&INT64, &b).unwrap(), [Value::Int(42)]);
    }

    proptest! {
        #[test]
        fn every_message_round_trips(seed in any::<u64>(), s in "\\PC{0,20}") {
            for m in MESSAGES.iter().copied().chain(SERVICES.iter().flat_map(|s| [s.request, s.response])) {
                let values: Vec<Value> = m.leaves().iter().enumerate().map(|(i, l)| {
                    let x = seed.rotate_left(i as u32 * 7);
                    match l.prim {
                        Prim::Bool => Value::Int((x & 1) as i64),
                        Prim::UInt8 => Value::Int((x & 0xff) as i64),
                        Prim::Int32 => Value::Int(x as i32 as i64),
                        Prim::UInt32 => Value::Int(x as u32 as i64),
                        Prim::Int64 => Value::Int(x as i64),
                        Prim::Float64 => Value::Float(f64::from_bits(x)),
                        Prim::String => Value::from(s.as_str()),
                    }
                }).collect();
                let back = decode(m, &encode(m, &values)).unwrap();
                prop_assert_eq!(back.len(), values.len());
                for (a, b) in back.iter().zip(&values) {
                    match (a, b) {
                        (Value::Float(x), Value::Float(y)) => prop_assert_eq!(x.to_bits(), y.to_bits()),
                        _ => prop_assert_eq!(a, b),
                    }
                }
            }
        }

        #[test]
        fn no_payload_makes_decode_panic(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
            for m in MESSAGES {
                let _ = decode(m, &bytes);
            }
        }
    }
}
