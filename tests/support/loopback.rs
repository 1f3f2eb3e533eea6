//! A zenoh session for a test's plant: peer mode, listening on one
//! 127.0.0.1 port, multicast scouting off, so that nothing leaves the
//! machine (shared by `tests/features` and `bridge/tests`).

use zenoh::Wait;

/// Opens the session listening on `tcp/127.0.0.1:PORT`.
pub fn listening(port: u16) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(c)
        .wait()
        .expect("the plant's session opens on loopback")
}
