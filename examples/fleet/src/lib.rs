//! The fleet example's plant: the world two RPL robots live in, over
//! plain zenoh with JSON payloads (docs/ros2.md, "A fleet").
//!
//! It publishes each robot's battery, reports an elder's fall until the
//! carer answers, serves each robot's `walk` queryable (a walk takes
//! 100 ms per metre) and keeps what the robots say. Everything is on the
//! endpoint it listens on; multicast scouting is off.
#![forbid(unsafe_code)]

use serde_json::json;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;

/// The robots, and their batteries: the carer's is too low to walk.
pub const ROBOTS: [(&str, f64); 2] = [("carer", 0.25), ("helper", 0.9)];
/// The room the elder falls in.
pub const FALL_ROOM: i64 = 3;

/// A running plant.
pub struct Plant {
    session: zenoh::Session,
    said: Arc<Mutex<Vec<String>>>,
    stop: Arc<AtomicBool>,
    ticker: Option<std::thread::JoinHandle<()>>,
    _decls: Vec<Box<dyn std::any::Any + Send>>,
}

impl Plant {
    /// Starts the plant listening on `listen` (`tcp/127.0.0.1:7448`).
    ///
    /// # Errors
    /// zenoh could not open the session or declare a key.
    pub fn start(listen: &str) -> Result<Plant, String> {
        let mut c = zenoh::Config::default();
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v).map_err(|e| format!("{k}: {e}"))
        };
        // A router, as rmw_zenohd is for ROS 2: it routes between the
        // robots that connect to it.
        set(&mut c, "mode", "\"router\"")?;
        set(&mut c, "listen/endpoints", &json!([listen]).to_string())?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        let session = zenoh::open(c).wait().map_err(|e| e.to_string())?;
        let said: Arc<Mutex<Vec<String>>> = Arc::default();
        let mut decls: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
        for (robot, _) in ROBOTS {
            let log = said.clone();
            let sub = session
                .declare_subscriber(format!("fleet/{robot}/say"))
                .callback(move |s| {
                    let text: String = serde_json::from_slice(&s.payload().to_bytes())
                        .unwrap_or_else(|_| "(not a JSON string)".into());
                    log.lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push(format!("{robot}: {text}"));
                })
                .wait()
                .map_err(|e| e.to_string())?;
            decls.push(Box::new(sub));
            let q = session
                .declare_queryable(format!("fleet/{robot}/walk"))
                .callback(|query| {
                    // A walk to x metres takes 100 ms a metre, off zenoh's
                    // thread; the reply completes the robot's call.
                    std::thread::spawn(move || {
                        let x = query
                            .payload()
                            .and_then(|p| {
                                serde_json::from_slice::<serde_json::Value>(&p.to_bytes()).ok()
                            })
                            .and_then(|v| v.get(0).and_then(|x| x.as_f64()))
                            .unwrap_or(0.0);
                        std::thread::sleep(Duration::from_millis((x.abs() * 100.0) as u64));
                        let _ = query.reply(query.key_expr().clone(), "true").wait();
                    });
                })
                .wait()
                .map_err(|e| e.to_string())?;
            decls.push(Box::new(q));
        }
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, stop2, said2) = (session.clone(), stop.clone(), said.clone());
        let ticker = std::thread::spawn(move || {
            let mut n = 0u64;
            while !stop2.load(Ordering::SeqCst) {
                for (robot, level) in ROBOTS {
                    let _ = s2
                        .put(format!("fleet/{robot}/battery"), level.to_string())
                        .wait();
                }
                // Every second until the carer answers.
                let answered = said2
                    .lock()
                    .map(|s| s.iter().any(|l| l.starts_with("carer:")))
                    .unwrap_or(false);
                if n % 10 == 0 && !answered {
                    let _ = s2
                        .put("fleet/elder/fall", json!([FALL_ROOM]).to_string())
                        .wait();
                }
                n += 1;
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        Ok(Plant {
            session,
            said,
            stop,
            ticker: Some(ticker),
            _decls: decls,
        })
    }

    /// What the robots have said, in arrival order (`robot: text`).
    pub fn said(&self) -> Vec<String> {
        self.said.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Stops the plant and closes its session.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.ticker.take() {
            let _ = t.join();
        }
        self._decls.clear();
        let _ = self.session.close().wait();
    }
}
