//! `fleet-plant [ENDPOINT]`: the fleet example's plant, printing what the
//! robots say (docs/ros2.md walks through it). Default endpoint
//! `tcp/127.0.0.1:7448`; stop it with Ctrl-C.
#![forbid(unsafe_code)]

fn main() {
    let listen = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "tcp/127.0.0.1:7448".into());
    let plant = match rpl_fleet::Plant::start(&listen) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: cannot start the plant on {listen}: {e}");
            std::process::exit(2);
        }
    };
    eprintln!(
        "plant on {listen}: an elder falls in room {}",
        rpl_fleet::FALL_ROOM
    );
    let mut seen = 0;
    loop {
        let said = plant.said();
        for line in &said[seen..] {
            println!("{line}");
        }
        seen = said.len();
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}
