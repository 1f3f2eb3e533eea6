//! A robot controller that embeds RPL: it steps the VM from its own control
//! loop, feeding sensor values from a small simulated robot (position,
//! battery, obstacles, trash, a microphone) and carrying out the program's
//! actions (walking, picking up, docking) over simulated time.
//!
//! ```sh
//! cargo run --release --example embed_controller
//! ```

use rpl::{Config, Linker, TickInputs, Type, Value, Vm};

/// The simulated robot: the host context every host function gets.
#[derive(Default)]
struct Robot {
    x: f64,
    y: f64,
    battery: f64,
    /// Where the legs are taking it, and the ticket to complete on arrival.
    walking: Option<(f64, f64, u64)>,
    /// Other actions in flight: (ticks left, ticket).
    busy: Vec<(u64, u64)>,
    /// Walks stopped before arriving: they complete with `false`.
    stopped: Vec<u64>,
    said: Vec<String>,
}

const PERIOD_MS: i64 = 10;
const SPEED: f64 = 1.0; // metres per second
const OBSTACLES: [(f64, f64); 2] = [(4.0, 4.5), (6.2, 2.0)];
const TRASH: [(f64, f64); 1] = [(2.5, 5.0)];

fn near(a: (f64, f64), b: (f64, f64), d: f64) -> bool {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt() < d
}

fn main() -> Result<(), rpl::Error> {
    let program = rpl::from_source(
        include_str!("elder_assistant.rpl"),
        "examples/elder_assistant.rpl",
    )?;
    // The host's functions, typed from their closures. Sync ones act at
    // once; async ones are started by the VM and completed by this loop.
    let mut linker = Linker::new();
    linker
        .context(Robot {
            x: 1.0,
            y: 1.0,
            battery: 0.35,
            ..Robot::default()
        })
        .func_wrap("say", |rb: &mut Robot, s: String| rb.said.push(s))
        .func_wrap("stop_motors", |rb: &mut Robot| {
            if let Some((_, _, ticket)) = rb.walking.take() {
                rb.stopped.push(ticket);
            }
        })
        .func_wrap("dispense_pill", || ());
    // Async externs give typed handles: their calls are told apart, and
    // their arguments read, with no lookup by name or position.
    let walk_to = linker.async_wrap::<(f64, f64), bool>("walk_to");
    let dock = linker.async_wrap::<(), bool>("dock");
    for name in ["pick_up", "sidestep", "call_family"] {
        linker.async_func(name, &[], Type::Bool);
    }
    let config = Config {
        period_us: PERIOD_MS * 1000,
        start_us: (8 * 60 + 59) * 60_000_000,
        ..Config::default()
    };
    let mut vm = Vm::new(program, linker, config)?;
    let battery = vm.sensor::<f64>("battery")?;
    let obstacle = vm.sensor::<bool>("obstacle")?;
    let trash = vm.sensor::<bool>("trash")?;
    let heard = vm.sensor::<String>("heard")?;
    let m = vm.module().clone();

    let mut inputs = TickInputs::default();
    let ticks_per_hour = 3_600_000 / PERIOD_MS as u64;
    let help_at = 2 * ticks_per_hour + 30 * 6_000; // 11:29
    let mut shown = 0usize;
    for tick in 0..3 * ticks_per_hour {
        // 1. Sensors from the simulated robot.
        let rb = vm.context::<Robot>().expect("the robot");
        let here = (rb.x, rb.y);
        inputs
            .set(battery, rb.battery)
            .set(obstacle, OBSTACLES.iter().any(|&o| near(here, o, 0.4)))
            .set(trash, TRASH.iter().any(|&t| near(here, t, 0.3)))
            .set(heard, if tick == help_at { "help" } else { "" }.into());
        // 2. One tick of the program.
        let report = vm.tick(&inputs)?;
        inputs.clear();
        for r in report.records {
            if matches!(
                r.body,
                rpl::trace::Body::Event { .. } | rpl::trace::Body::State { .. }
            ) && shown < 60
            {
                let t = (8 * 3600 + 59 * 60) * 1000 + r.t_us / 1000;
                println!(
                    "{:02}:{:02}:{:02}  {}",
                    t / 3_600_000,
                    t / 60_000 % 60,
                    t / 1000 % 60,
                    r.to_json(&m)
                );
                shown += 1;
            }
        }
        // 3. Start the actions the program asked for.
        let (calls, cancelled) = (report.async_calls.to_vec(), report.cancelled.to_vec());
        let rb = vm.context_mut::<Robot>().expect("the robot");
        for call in calls {
            if let Some((tx, ty)) = walk_to.args(&call) {
                rb.walking = Some((tx, ty, call.ticket));
            } else if dock.args(&call).is_some() {
                rb.walking = Some((0.0, 0.0, call.ticket));
            } else {
                rb.busy.push((200, call.ticket)); // two seconds
            }
        }
        // 4. Advance the simulated world by one tick and complete actions.
        let dt = PERIOD_MS as f64 / 1000.0;
        if let Some((tx, ty, ticket)) = rb.walking {
            let (dx, dy) = (tx - rb.x, ty - rb.y);
            let d = (dx * dx + dy * dy).sqrt();
            if d <= SPEED * dt {
                rb.x = tx;
                rb.y = ty;
                rb.walking = None;
                walk_to.complete(&mut inputs, ticket, true);
            } else {
                rb.x += dx / d * SPEED * dt;
                rb.y += dy / d * SPEED * dt;
            }
            rb.battery = (rb.battery - 0.00002).max(0.0);
        } else if near((rb.x, rb.y), (0.0, 0.0), 0.01) {
            rb.battery = (rb.battery + 0.00005).min(1.0);
        }
        // A walk stopped by `stop_motors` returns false: it did not arrive.
        for t in std::mem::take(&mut rb.stopped) {
            walk_to.complete(&mut inputs, t, false);
        }
        let mut done = Vec::new();
        rb.busy.retain_mut(|(left, ticket)| {
            *left -= 1;
            if *left == 0 {
                done.push(*ticket);
            }
            *left > 0
        });
        for t in done {
            inputs.completions.push((t, Ok(Value::Int(1))));
        }
        // A quit or faulted behaviour cancels its call: drop that work.
        for t in cancelled {
            rb.busy.retain(|&(_, x)| x != t);
            if rb.walking.is_some_and(|w| w.2 == t) {
                rb.walking = None;
            }
        }
    }
    let rb = vm.context::<Robot>().expect("the robot");
    println!(
        "\nafter three hours: robot at ({:.1}, {:.1}), battery {:.2}",
        rb.x, rb.y, rb.battery
    );
    println!("the robot said:");
    for s in &rb.said {
        println!("  {s}");
    }
    Ok(())
}
