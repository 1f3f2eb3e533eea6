//! What the bridge's end-to-end tests share: a plant session on loopback
//! and the bridge on rpl's Runtime.
#![allow(dead_code)]

use rpl::runtime::{Runtime, SendError};
use rpl_bridge::binding::Binding;
use rpl_bridge::live::Bridge;
use std::sync::{Arc, Mutex};
use zenoh::Wait;

/// The plant's zenoh session, listening on a free loopback port.
pub fn plant() -> (zenoh::Session, u16) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    (loopback::listening(port), port)
}

/// Every JSON payload the plant receives on `key`.
pub fn collect(
    plant: &zenoh::Session,
    key: &str,
) -> (
    Arc<Mutex<Vec<serde_json::Value>>>,
    zenoh::pubsub::Subscriber<()>,
) {
    let got: Arc<Mutex<Vec<serde_json::Value>>> = Arc::default();
    let g2 = got.clone();
    let sub = plant
        .declare_subscriber(key)
        .callback(move |s| {
            g2.lock()
                .unwrap()
                .push(serde_json::from_slice(&s.payload().to_bytes()).unwrap())
        })
        .wait()
        .unwrap();
    (got, sub)
}

/// The bridge linked into a VM at 1 ms ticks on a Runtime, receiving.
pub fn start(
    program: rpl::Verified,
    binding: &Binding,
    module: &rpl::Module,
    input_capacity: usize,
) -> (Bridge, Runtime) {
    let mut bridge = Bridge::open(binding, module).unwrap();
    let mut linker = rpl::Linker::new();
    bridge.link(binding, module, &mut linker);
    let config = rpl::Config {
        period_us: 1000,
        ..rpl::Config::default()
    };
    let vm = rpl::Vm::new(program, linker, config).unwrap();
    let rt = Runtime::builder(vm)
        .input_capacity(input_capacity)
        .spawn()
        .unwrap();
    let inputs = rt.inputs();
    bridge
        .start(binding, move |i| {
            inputs.send(i).map_err(|e| match e {
                SendError::Full(_) => "full".to_owned(),
                SendError::Stopped(_) => "stopped".to_owned(),
            })
        })
        .unwrap();
    (bridge, rt)
}

#[path = "../../../tests/support/loopback.rs"]
mod loopback;
#[path = "../../../tests/support/poll.rs"]
mod poll;
pub use poll::until;
