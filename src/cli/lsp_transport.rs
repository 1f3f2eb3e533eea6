//! `rpl lsp`'s stdio framing, in place of lsp-server's: a frame's declared
//! length is checked before anything is allocated for it (lsp-server sized
//! its buffer from the header: `Content-Length: 10000000000` aborted the
//! server), and a frame that is not a JSON-RPC message (bad JSON, no
//! length) is answered with a JSON-RPC error and the server keeps serving.

use super::framing::{read_body, Body};
use crossbeam_channel::Receiver;
use lsp_server::Message;
use std::io::{BufRead, Write};

/// What the writer sends: a message, or an error frame the reader answers
/// on its own (a parse error has no request id to put in a `Response`).
enum Out {
    Message(Message),
    Raw(String),
}

/// The reader's and writer's threads.
pub struct IoThreads {
    reader: std::thread::JoinHandle<()>,
    writer: std::thread::JoinHandle<std::io::Result<()>>,
}

impl IoThreads {
    /// Waits for both; the writer's error, if it had one.
    pub fn join(self) -> std::io::Result<()> {
        let _ = self.reader.join();
        self.writer
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("the writer panicked")))
    }
}

/// A JSON-RPC error frame with a null id (JSON-RPC 2.0 §5.1).
fn error(code: i64, message: &str) -> String {
    serde_json::json!({"jsonrpc": "2.0", "id": null, "error": {"code": code, "message": message}})
        .to_string()
}

/// One frame's result.
enum Frame {
    Message(Message),
    /// Answer this error and read on.
    Bad(String),
    /// The stream cannot be read on (ended, or a body too large to skip
    /// or trust): stop.
    End(Option<String>),
}

fn frame(r: &mut impl BufRead) -> Frame {
    match read_body(r) {
        Body::End(None) => Frame::End(None),
        // Over the limit is a request the server cannot take; a read error
        // or a body cut short is the stream's.
        Body::End(Some(m)) if m.starts_with("a frame of") => Frame::End(Some(error(-32600, &m))),
        Body::End(Some(m)) => Frame::End(Some(error(-32700, &m))),
        Body::Bad(m) => Frame::Bad(error(-32600, &m)),
        Body::Bytes(body) => match serde_json::from_slice::<Message>(&body) {
            Ok(m) => Frame::Message(m),
            Err(e) => Frame::Bad(error(-32700, &format!("not a JSON-RPC message: {e}"))),
        },
    }
}

/// The connection on stdin and stdout.
pub fn stdio() -> (lsp_server::Connection, IoThreads) {
    let (to_server, from_client) = crossbeam_channel::bounded::<Message>(0);
    let (to_client, from_server) = crossbeam_channel::bounded::<Message>(0);
    let (raw_tx, raw_rx) = crossbeam_channel::unbounded::<String>();
    let reader = std::thread::spawn(move || {
        let stdin = std::io::stdin();
        let mut r = stdin.lock();
        loop {
            match frame(&mut r) {
                Frame::Message(m) => {
                    let exit = matches!(&m, Message::Notification(n) if n.method == "exit");
                    if to_server.send(m).is_err() || exit {
                        return;
                    }
                }
                Frame::Bad(e) => {
                    let _ = raw_tx.send(e);
                }
                Frame::End(e) => {
                    if let Some(e) = e {
                        let _ = raw_tx.send(e);
                    }
                    return;
                }
            }
        }
    });
    let writer = std::thread::spawn(move || write_all(&from_server, &raw_rx));
    (
        lsp_server::Connection {
            sender: to_client,
            receiver: from_client,
        },
        IoThreads { reader, writer },
    )
}

fn write_all(messages: &Receiver<Message>, raw: &Receiver<String>) -> std::io::Result<()> {
    let stdout = std::io::stdout();
    let mut w = stdout.lock();
    let send = |out: Out, w: &mut std::io::StdoutLock| -> std::io::Result<()> {
        match out {
            Out::Message(m) => m.write(w),
            Out::Raw(text) => {
                write!(w, "Content-Length: {}\r\n\r\n{text}", text.len())?;
                w.flush()
            }
        }
    };
    let mut raw_open = true;
    loop {
        let out = if raw_open {
            crossbeam_channel::select! {
                recv(messages) -> m => match m { Ok(m) => Out::Message(m), Err(_) => break },
                recv(raw) -> r => match r { Ok(r) => Out::Raw(r), Err(_) => { raw_open = false; continue } },
            }
        } else {
            match messages.recv() {
                Ok(m) => Out::Message(m),
                Err(_) => break,
            }
        };
        send(out, &mut w)?;
    }
    // Error frames the reader left (its last words before it stopped).
    for r in raw.try_iter() {
        send(Out::Raw(r), &mut w)?;
    }
    Ok(())
}
