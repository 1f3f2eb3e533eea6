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

/// The binding text `bridge/tests/bridge/fixtures/NAME`, in which a test
/// replaces `PORT` (and `DIR`) with its own.
pub fn fixture(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bridge/fixtures")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The CLI's output loop, in a thread: `each` sees every tick's output
/// until [`Reader::stop`].
pub struct Reader {
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

impl Reader {
    pub fn spawn(
        rt: &Runtime,
        mut each: impl FnMut(&rpl::runtime::TickOutput) + Send + 'static,
    ) -> Reader {
        let rx = rt.outputs().clone();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let s2 = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            while !s2.load(std::sync::atomic::Ordering::SeqCst) {
                if let Ok(o) = rx.recv_timeout(std::time::Duration::from_millis(10)) {
                    each(&o);
                }
            }
        });
        Reader { stop, thread }
    }

    /// Ends the loop, then the bridge's receiving and the runtime.
    pub fn stop(self, bridge: &Bridge, rt: Runtime) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        self.thread.join().expect("the reader ends");
        bridge.stop_receiving();
        let _ = rt.shutdown();
    }
}
