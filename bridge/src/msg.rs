//! The ROS 2 message and service types the bridge knows: one table, from
//! which the wire layout (CDR), the field paths a binding names, the DDS
//! type name and the type hash (REP 2011, [`crate::rihs`]) all follow.

use rpl_bytecode::Type;

/// A primitive field, as ROS 2 declares it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prim {
    /// `bool`
    Bool,
    /// `uint8`
    UInt8,
    /// `int32`
    Int32,
    /// `uint32`
    UInt32,
    /// `int64`
    Int64,
    /// `float64`
    Float64,
    /// `string` (unbounded)
    String,
}

impl Prim {
    /// REP 2011's field type id (`type_description_interfaces/FieldType`).
    pub fn type_id(self) -> u8 {
        match self {
            Prim::UInt8 => 3,
            Prim::Int32 => 6,
            Prim::UInt32 => 7,
            Prim::Int64 => 8,
            Prim::Float64 => 11,
            Prim::Bool => 15,
            Prim::String => 17,
        }
    }

    /// The RPL type a field of this kind carries.
    pub fn rpl_type(self) -> Type {
        match self {
            Prim::Bool => Type::Bool,
            Prim::UInt8 | Prim::Int32 | Prim::UInt32 | Prim::Int64 => Type::Int,
            Prim::Float64 => Type::Float,
            Prim::String => Type::String,
        }
    }
}

/// What a field holds.
#[derive(Clone, Copy, Debug)]
pub enum Field {
    /// One primitive.
    Prim(Prim),
    /// A fixed array of primitives (`char[16]` in service metadata).
    Array(Prim, u32),
    /// A nested message.
    Nested(&'static Msg),
    /// A sequence of at most `n` nested messages (service events).
    Bounded(&'static Msg, u32),
}

/// A message type.
#[derive(Debug)]
pub struct Msg {
    /// Its ROS name, `package/msg/Name`.
    pub name: &'static str,
    /// Its fields, in declaration (and wire) order.
    pub fields: &'static [(&'static str, Field)],
}

/// A service type: its request and response, and the event message REP
/// 2011 hashes with them.
#[derive(Debug)]
pub struct Srv {
    /// Its ROS name, `package/srv/Name`.
    pub name: &'static str,
    /// The request message.
    pub request: &'static Msg,
    /// The response message.
    pub response: &'static Msg,
    /// `…_Event`, which ROS 2 derives for service introspection.
    pub event: &'static Msg,
}

const fn p(name: &'static str, prim: Prim) -> (&'static str, Field) {
    (name, Field::Prim(prim))
}

static XYZ: [(&str, Field); 3] = [
    p("x", Prim::Float64),
    p("y", Prim::Float64),
    p("z", Prim::Float64),
];

/// `std_msgs/msg/Bool`.
pub static BOOL: Msg = Msg {
    name: "std_msgs/msg/Bool",
    fields: &[p("data", Prim::Bool)],
};
/// `std_msgs/msg/Int64`.
pub static INT64: Msg = Msg {
    name: "std_msgs/msg/Int64",
    fields: &[p("data", Prim::Int64)],
};
/// `std_msgs/msg/Float64`.
pub static FLOAT64: Msg = Msg {
    name: "std_msgs/msg/Float64",
    fields: &[p("data", Prim::Float64)],
};
/// `std_msgs/msg/String`.
pub static STRING: Msg = Msg {
    name: "std_msgs/msg/String",
    fields: &[p("data", Prim::String)],
};
/// `geometry_msgs/msg/Vector3`.
pub static VECTOR3: Msg = Msg {
    name: "geometry_msgs/msg/Vector3",
    fields: &XYZ,
};
/// `geometry_msgs/msg/Point`.
pub static POINT: Msg = Msg {
    name: "geometry_msgs/msg/Point",
    fields: &XYZ,
};
/// `geometry_msgs/msg/Pose2D`.
pub static POSE2D: Msg = Msg {
    name: "geometry_msgs/msg/Pose2D",
    fields: &[
        p("x", Prim::Float64),
        p("y", Prim::Float64),
        p("theta", Prim::Float64),
    ],
};
/// `geometry_msgs/msg/Twist`.
pub static TWIST: Msg = Msg {
    name: "geometry_msgs/msg/Twist",
    fields: &[
        ("linear", Field::Nested(&VECTOR3)),
        ("angular", Field::Nested(&VECTOR3)),
    ],
};

static TIME: Msg = Msg {
    name: "builtin_interfaces/msg/Time",
    fields: &[p("sec", Prim::Int32), p("nanosec", Prim::UInt32)],
};
static SERVICE_EVENT_INFO: Msg = Msg {
    name: "service_msgs/msg/ServiceEventInfo",
    fields: &[
        p("event_type", Prim::UInt8),
        ("stamp", Field::Nested(&TIME)),
        ("client_gid", Field::Array(Prim::UInt8, 16)),
        p("sequence_number", Prim::Int64),
    ],
};

macro_rules! service {
    ($stat:ident, $name:literal, $req:ident = [$($rf:expr),*], $resp:ident = [$($pf:expr),*], $ev:ident) => {
        static $req: Msg = Msg { name: concat!($name, "_Request"), fields: &[$($rf),*] };
        static $resp: Msg = Msg { name: concat!($name, "_Response"), fields: &[$($pf),*] };
        static $ev: Msg = Msg {
            name: concat!($name, "_Event"),
            fields: &[
                ("info", Field::Nested(&SERVICE_EVENT_INFO)),
                ("request", Field::Bounded(&$req, 1)),
                ("response", Field::Bounded(&$resp, 1)),
            ],
        };
        #[doc = concat!("`", $name, "`.")]
        pub static $stat: Srv = Srv { name: $name, request: &$req, response: &$resp, event: &$ev };
    };
}

// An empty message has one member on the wire, as ROS 2 generates it.
service!(
    TRIGGER,
    "std_srvs/srv/Trigger",
    TRIGGER_REQ = [p("structure_needs_at_least_one_member", Prim::UInt8)],
    TRIGGER_RESP = [p("success", Prim::Bool), p("message", Prim::String)],
    TRIGGER_EVENT
);
service!(
    SET_BOOL,
    "std_srvs/srv/SetBool",
    SET_BOOL_REQ = [p("data", Prim::Bool)],
    SET_BOOL_RESP = [p("success", Prim::Bool), p("message", Prim::String)],
    SET_BOOL_EVENT
);

/// Every message type a binding may name.
pub static MESSAGES: [&Msg; 8] = [
    &BOOL, &INT64, &FLOAT64, &STRING, &VECTOR3, &POINT, &POSE2D, &TWIST,
];
/// Every service type a binding may name.
pub static SERVICES: [&Srv; 2] = [&TRIGGER, &SET_BOOL];

/// The message type called `name` (`std_msgs/msg/Bool`; `std_msgs/Bool`
/// is accepted too).
pub fn message(name: &str) -> Option<&'static Msg> {
    MESSAGES
        .iter()
        .copied()
        .find(|m| m.name == name || short(m.name) == name)
}

/// The service type called `name` (`std_srvs/srv/Trigger` or
/// `std_srvs/Trigger`).
pub fn service(name: &str) -> Option<&'static Srv> {
    SERVICES
        .iter()
        .copied()
        .find(|s| s.name == name || short(s.name) == name)
}

fn short(name: &str) -> String {
    name.replacen("/msg/", "/", 1).replacen("/srv/", "/", 1)
}

/// The DDS name rmw_zenoh puts in key expressions:
/// `std_msgs/msg/Bool` → `std_msgs::msg::dds_::Bool_`.
pub fn dds_name(ros_name: &str) -> String {
    match ros_name.rsplit_once('/') {
        Some((pkg, leaf)) => format!("{}::dds_::{leaf}_", pkg.replace('/', "::")),
        None => ros_name.to_owned(),
    }
}

/// One primitive leaf of a message, with its dotted path (`linear.x`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Leaf {
    /// The path from the message's root.
    pub path: String,
    /// Its kind.
    pub prim: Prim,
}

impl Msg {
    /// The primitive leaves, in wire order. (Arrays and sequences do not
    /// occur in the types a binding maps, only in service events.)
    pub fn leaves(&self) -> Vec<Leaf> {
        let mut out = Vec::new();
        self.collect("", &mut out);
        out
    }

    fn collect(&self, prefix: &str, out: &mut Vec<Leaf>) {
        for (name, f) in self.fields {
            let path = if prefix.is_empty() {
                (*name).to_owned()
            } else {
                format!("{prefix}.{name}")
            };
            match f {
                Field::Prim(prim) => out.push(Leaf { path, prim: *prim }),
                Field::Nested(m) => m.collect(&path, out),
                Field::Array(..) | Field::Bounded(..) => {}
            }
        }
    }

    /// The index of the leaf at `path` among [`Msg::leaves`].
    pub fn leaf(&self, path: &str) -> Option<(usize, Prim)> {
        self.leaves()
            .iter()
            .enumerate()
            .find(|(_, l)| l.path == path)
            .map(|(i, l)| (i, l.prim))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_rmw_zenoh() {
        assert_eq!(dds_name(BOOL.name), "std_msgs::msg::dds_::Bool_");
        assert_eq!(dds_name(TWIST.name), "geometry_msgs::msg::dds_::Twist_");
        assert_eq!(dds_name(TRIGGER.name), "std_srvs::srv::dds_::Trigger_");
    }

    #[test]
    fn leaves_flatten_nested_messages_in_wire_order() {
        let paths: Vec<String> = TWIST.leaves().into_iter().map(|l| l.path).collect();
        assert_eq!(
            paths,
            [
                "linear.x",
                "linear.y",
                "linear.z",
                "angular.x",
                "angular.y",
                "angular.z"
            ]
        );
        assert_eq!(TWIST.leaf("angular.z"), Some((5, Prim::Float64)));
        assert_eq!(TWIST.leaf("angular"), None);
        assert_eq!(POSE2D.leaf("theta"), Some((2, Prim::Float64)));
    }

    #[test]
    fn names_resolve_long_and_short() {
        assert!(std::ptr::eq(message("std_msgs/Bool").unwrap(), &BOOL));
        assert!(std::ptr::eq(
            message("geometry_msgs/msg/Twist").unwrap(),
            &TWIST
        ));
        assert!(message("std_msgs/msg/Nope").is_none());
        assert!(std::ptr::eq(
            service("std_srvs/SetBool").unwrap(),
            &SET_BOOL
        ));
    }
}
