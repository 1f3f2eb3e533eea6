//! A binding's quality of service, as ROS 2 names it, and how rmw_zenoh
//! writes it into liveliness tokens (`qos_to_keyexpr` in its
//! `liveliness_utils.cpp`: each field that differs from rmw_zenoh's own
//! default, `qos.cpp`, else empty).

/// Reliability, durability and history of one topic binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (retransmitted, and a full queue blocks a keep-all
    /// publisher) or best effort.
    pub reliable: bool,
    /// Transient local: a late-joining subscriber gets the last `depth`
    /// messages from the publisher's cache (`/tf_static`, `/map`).
    pub transient_local: bool,
    /// Keep last `n`, or keep all (`None`).
    pub depth: Option<u32>,
}

impl Qos {
    /// ROS 2's default profile: reliable, volatile, keep last 10.
    pub const DEFAULT: Qos = Qos {
        reliable: true,
        transient_local: false,
        depth: Some(10),
    };

    /// rclcpp's `SensorDataQoS`: best effort, volatile, keep last 5.
    pub const SENSOR_DATA: Qos = Qos {
        reliable: false,
        transient_local: false,
        depth: Some(5),
    };

    /// The named profile: `default`, `sensor_data`, or `latched`
    /// (reliable, transient local, keep last 1, as `/tf_static` and
    /// `/robot_description` are published).
    pub fn preset(name: &str) -> Option<Qos> {
        match name {
            "default" => Some(Qos::DEFAULT),
            "sensor_data" => Some(Qos::SENSOR_DATA),
            "latched" => Some(Qos {
                reliable: true,
                transient_local: true,
                depth: Some(1),
            }),
            _ => None,
        }
    }

    /// How many messages the history keeps: the depth, or for keep-all
    /// rmw_zenoh's default depth.
    pub fn history_depth(&self) -> usize {
        self.depth.unwrap_or(RMW_ZENOH_DEPTH) as usize
    }

    /// The token's QoS field:
    /// `reliability:durability:history,depth:deadline:lifespan:liveliness`,
    /// each part empty where it is rmw_zenoh's default (reliable, volatile,
    /// keep last, depth 42, infinite deadline and lifespan, automatic
    /// liveliness with an infinite lease).
    pub fn token(&self) -> String {
        let reliability = if self.reliable { "" } else { "2" };
        let durability = if self.transient_local { "1" } else { "" };
        let (history, depth) = match self.depth {
            Some(RMW_ZENOH_DEPTH) => (String::new(), String::new()),
            Some(n) => (String::new(), n.to_string()),
            None => ("2".to_owned(), String::new()),
        };
        format!("{reliability}:{durability}:{history},{depth}:,:,:,,")
    }
}

impl Default for Qos {
    fn default() -> Self {
        Qos::DEFAULT
    }
}

/// rmw_zenoh's default depth (`RMW_ZENOH_DEFAULT_HISTORY_DEPTH`).
const RMW_ZENOH_DEPTH: u32 = 42;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_leave_rmw_zenohs_defaults_empty() {
        // rmw_qos_profile_default as rmw_zenoh writes it.
        assert_eq!(Qos::DEFAULT.token(), "::,10:,:,:,,");
        // best effort = 2, transient local = 1, keep all = 2 (rmw/types.h).
        assert_eq!(Qos::SENSOR_DATA.token(), "2::,5:,:,:,,");
        assert_eq!(Qos::preset("latched").unwrap().token(), ":1:,1:,:,:,,");
        let all = Qos {
            depth: None,
            ..Qos::DEFAULT
        };
        assert_eq!(all.token(), "::2,:,:,:,,");
        assert_eq!(
            Qos {
                depth: Some(42),
                ..Qos::DEFAULT
            }
            .token(),
            "::,:,:,:,,"
        );
        assert_eq!(all.history_depth(), 42);
        assert_eq!(Qos::preset("fast"), None);
    }
}
