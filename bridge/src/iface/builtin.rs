//! The interfaces found without any folder: the standard messages and
//! services the bridge's first table knew, and the types that services and
//! actions are built from. A folder on the search path that defines one of
//! these takes precedence. Field lists only, written for RPL (no comments).

/// (name, definition).
static BUILTIN: [(&str, &str); 21] = [
    ("std_msgs/msg/Bool", "bool data\n"),
    ("std_msgs/msg/Int64", "int64 data\n"),
    ("std_msgs/msg/Float64", "float64 data\n"),
    ("std_msgs/msg/String", "string data\n"),
    ("std_msgs/msg/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"),
    ("geometry_msgs/msg/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/msg/Pose2D", "float64 x\nfloat64 y\nfloat64 theta\n"),
    ("geometry_msgs/msg/Twist", "Vector3 linear\nVector3 angular\n"),
    ("std_srvs/srv/Trigger", "---\nbool success\nstring message\n"),
    ("std_srvs/srv/SetBool", "bool data\n---\nbool success\nstring message\n"),
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/msg/Duration", "int32 sec\nuint32 nanosec\n"),
    (
        "service_msgs/msg/ServiceEventInfo",
        "uint8 REQUEST_SENT = 0\nuint8 REQUEST_RECEIVED = 1\nuint8 RESPONSE_SENT = 2\nuint8 RESPONSE_RECEIVED = 3\n\
         uint8 event_type\nbuiltin_interfaces/Time stamp\nchar[16] client_gid\nint64 sequence_number\n",
    ),
    ("unique_identifier_msgs/msg/UUID", "uint8[16] uuid\n"),
    (
        "action_msgs/msg/GoalStatus",
        "int8 STATUS_UNKNOWN = 0\nint8 STATUS_ACCEPTED = 1\nint8 STATUS_EXECUTING = 2\nint8 STATUS_CANCELING = 3\n\
         int8 STATUS_SUCCEEDED = 4\nint8 STATUS_CANCELED = 5\nint8 STATUS_ABORTED = 6\n\
         action_msgs/GoalInfo goal_info\nint8 status\n",
    ),
    (
        "action_msgs/msg/GoalInfo",
        "unique_identifier_msgs/UUID goal_id\nbuiltin_interfaces/Time stamp\n",
    ),
    ("action_msgs/msg/GoalStatusArray", "GoalStatus[] status_list\n"),
    (
        "action_msgs/srv/CancelGoal",
        "int8 ERROR_NONE = 0\nint8 ERROR_REJECTED = 1\nint8 ERROR_UNKNOWN_GOAL_ID = 2\nint8 ERROR_GOAL_TERMINATED = 3\n\
         GoalInfo goal_info\n---\nint8 return_code\nGoalInfo[] goals_canceling\n",
    ),
    ("rosgraph_msgs/msg/Clock", "builtin_interfaces/Time clock\n"),
    (
        "rcl_interfaces/msg/Log",
        "byte DEBUG = 10\nbyte INFO = 20\nbyte WARN = 30\nbyte ERROR = 40\nbyte FATAL = 50\n\
         builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line\n",
    ),
];

/// The built-in definition of `name` (`pkg/kind/Name`), if there is one.
pub fn find(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|b| b.0 == name).map(|b| b.1)
}

/// Every built-in name.
pub fn names() -> impl Iterator<Item = &'static str> {
    BUILTIN.iter().map(|b| b.0)
}
