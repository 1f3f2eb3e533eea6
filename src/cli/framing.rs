//! The `Content-Length` framing that the Language Server Protocol and the
//! Debug Adapter Protocol share: a frame's declared length is checked
//! before anything is allocated for it, and a frame without a length is
//! told apart from a stream that cannot be followed.

use std::io::{BufRead, Read};

/// The largest frame taken: the front end's source limit, and some room
/// for the JSON around a document's text.
pub const MAX_FRAME: usize = (64 << 20) + (1 << 20);

/// One frame read.
pub enum Body {
    /// Its bytes.
    Bytes(Vec<u8>),
    /// A frame without a valid length: answer this and read on.
    Bad(String),
    /// The stream cannot be read on (ended: `None`; or a body too large
    /// to skip or trust, or cut short: why).
    End(Option<String>),
}

/// Reads the next frame's body.
pub fn read_body(r: &mut impl BufRead) -> Body {
    let mut len: Option<usize> = None;
    let mut any = false;
    loop {
        let mut line = String::new();
        // A header line is short; one without an end is cut at 1 KiB.
        match r.by_ref().take(1024).read_line(&mut line) {
            Ok(0) => return Body::End(None),
            Ok(_) => {}
            Err(e) => return Body::End(Some(format!("cannot read: {e}"))),
        }
        let l = line.trim_end_matches(['\r', '\n']);
        if l.is_empty() {
            if any {
                break;
            }
            continue;
        }
        any = true;
        if let Some(v) = l
            .split_once(':')
            .filter(|(k, _)| k.eq_ignore_ascii_case("content-length"))
            .map(|(_, v)| v.trim())
        {
            match v.parse::<u64>() {
                Ok(n) if n <= MAX_FRAME as u64 => len = Some(n as usize),
                Ok(n) => {
                    return Body::End(Some(format!(
                        "a frame of {n} bytes, over the limit of {MAX_FRAME}: the stream cannot be followed past it"
                    )))
                }
                Err(_) => len = None,
            }
        }
    }
    let Some(n) = len else {
        return Body::Bad("a frame without a valid Content-Length".into());
    };
    let mut body = vec![0u8; n];
    if let Err(e) = r.read_exact(&mut body) {
        return Body::End(Some(format!("a frame cut short: {e}")));
    }
    Body::Bytes(body)
}
