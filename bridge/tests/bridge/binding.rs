//! The binding file, checked against a program: what a good one resolves
//! to, and that each mistake names the file, the key and its line.

use rpl_bridge::binding::{Binding, Mode, Protocol};
use rpl_bridge::codec::Codec;
use rpl_bytecode::{Module, Value};

/// A Twist in CDR: the header, then linear.x/y/z and angular.x/y/z.
fn twist(v: [f64; 6]) -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    for x in v {
        b.extend(x.to_le_bytes());
    }
    b
}

const PROGRAM: &str = "
sensor battery: float;
sensor bumper: bool;
sensor heard: string;
extern fn drive(v: float, w: float);
extern fn say(text: string);
extern async fn dock() -> bool;
extern async fn arm(enable: bool) -> string;
@Go (speed: float);
@Help (room: int, who: string);
$Idle { wait 1s; }
#@Go { join $Idle; }
";

fn module(src: &str) -> Module {
    rpl_compiler::compile(src, "robot.rpl")
        .expect("the test program compiles")
        .module
}

const GOOD: &str = include_str!("fixtures/good.bind.toml");

#[test]
fn a_good_binding_resolves_every_name() {
    let b = Binding::parse(GOOD, "robot.bind.toml", &module(PROGRAM)).expect("a good binding");
    assert_eq!(b.session.mode, Mode::Client);
    assert_eq!(b.session.protocol, Protocol::Ros2);
    assert_eq!((b.session.domain, b.session.namespace.as_str()), (7, "/r1"));
    assert!(
        !b.session.scouting,
        "multicast scouting is off unless asked for"
    );
    assert_eq!(b.sensors.len(), 2);
    assert_eq!(b.sensors[0].initial, Some(Value::Float(0.5)));
    assert!(matches!(&b.sensors[1].codec, Codec::Cdr(p) if p.msg.name == "std_msgs/msg/Bool"));
    let all = twist([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!(b.events[0].codec.decode(&all).unwrap(), [Value::Float(1.0)]);
    assert_eq!(
        b.publishes[0]
            .codec
            .encode(&[Value::Float(0.5), Value::Float(-1.0)])
            .unwrap(),
        twist([0.5, 0.0, 0.0, 0.0, 0.0, -1.0]),
        "linear.x and angular.z, the rest zero"
    );
    assert_eq!(
        b.publishes[1].codec.encode(&[Value::from("hi")]).unwrap(),
        [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0],
        "one-field messages need no args"
    );
    let call = |s: &str| b.calls.iter().find(|c| c.service == s).unwrap();
    // Trigger's response: success, then message.
    let reply = [0, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0];
    assert_eq!(
        call("/dock").response.decode(&reply).unwrap(),
        [Value::Int(1)],
        "Trigger's only bool: success"
    );
    assert_eq!(
        call("/dock").timeout_ms,
        rpl_bridge::binding::DEFAULT_TIMEOUT_MS
    );
    assert_eq!(
        call("/arm").request.encode(&[Value::Int(1)]).unwrap(),
        [0, 1, 0, 0, 1]
    );
    assert_eq!(
        call("/arm").response.decode(&reply).unwrap(),
        [Value::from("ok")]
    );
}

#[test]
fn plain_zenoh_takes_raw_json_and_keys_as_written() {
    let program = PROGRAM.to_owned() + "extern async fn walk_to(x: float, y: float) -> bool;";
    let text = include_str!("fixtures/plain_zenoh.bind.toml");
    let b = Binding::parse(text, "robot.bind.toml", &module(&program)).expect("plain binding");
    assert!(matches!(b.sensors[0].codec, Codec::Raw(_)));
    assert_eq!(
        b.events[0].codec.decode(br#"[3, "ann"]"#).unwrap(),
        [Value::Int(3), Value::from("ann")]
    );
    assert!(matches!(b.publishes[1].codec, Codec::Json(_)));
    let walk = b.calls.iter().find(|c| c.service == "robot/walk").unwrap();
    assert_eq!(walk.timeout_ms, 250);
    assert_eq!(walk.control.as_deref(), Some("robot/walk/control"));
}

fn err(text: &str, program: &str) -> rpl_bridge::binding::BindError {
    match Binding::parse(text, "robot.bind.toml", &module(program)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn every_mistake_names_the_file_the_key_and_the_line() {
    // (replace, with, the key, the message starts) — the line is where
    // the replacement's first line is.
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            "type = \"std_msgs/msg/Float64\"",
            "type = \"std_msgs/msg/Float99\"",
            "sensors.battery.type",
            "message type `std_msgs/msg/Float99`: no definition of `std_msgs/msg/Float99`",
        ),
        (
            "[sensors.bumper]",
            "[sensors.bumpr]",
            "sensors.bumpr",
            "the program has no sensor `bumpr`",
        ),
        (
            "args = [\"linear.x\"]",
            "args = [\"linear.q\"]",
            "events.Go.args",
            "`geometry_msgs/msg/Twist` has no field `linear.q`",
        ),
        (
            "args = [\"linear.x\", \"angular.z\"]",
            "args = [\"linear.x\"]",
            "externs.drive.args",
            "names 1 fields, the program has 2 values",
        ),
        (
            "mode = \"client\"",
            "mode = \"router\"",
            "session.mode",
            "unknown mode `router`",
        ),
        (
            "domain = 7",
            "domain = 400",
            "session.domain",
            "must be a ROS domain id",
        ),
        (
            "namespace = \"/r1\"",
            "namespace = \"r1/\"",
            "session.namespace",
            "must be empty or start with `/`",
        ),
        (
            "connect = [\"tcp/127.0.0.1:7447\"]",
            "connect = [\"127.0.0.1\"]",
            "session.connect",
            "`127.0.0.1` is not a zenoh endpoint",
        ),
        (
            "initial = 0.5",
            "initial = \"full\"",
            "sensors.battery.initial",
            "must be a float value",
        ),
        (
            "node = \"robot\"",
            "node = \"robot\"\nspeed = 3",
            "session.speed",
            "unknown key",
        ),
        (
            "topic = \"/speech\"\ntype = \"std_msgs/msg/String\"",
            "topic = \"/speech\"\ntype = \"std_msgs/msg/Bool\"",
            "externs.say.type",
            "field `data` of `std_msgs/msg/Bool` is bool",
        ),
        (
            "type = \"std_srvs/srv/Trigger\"",
            "type = \"std_srvs/srv/Nope\"",
            "externs.dock.type",
            "service type `std_srvs/srv/Nope`: no definition of `std_srvs/srv/Nope`",
        ),
        (
            "result = \"message\"",
            "result = \"success\"",
            "externs.arm.result",
            "field `success` of `std_srvs/srv/SetBool_Response` is bool",
        ),
    ];
    for (from, to, key, msg) in cases {
        assert!(GOOD.contains(from), "case setup: {from}");
        let text = GOOD.replacen(from, to, 1);
        let at = GOOD.find(from).unwrap() + to.rfind('\n').map_or(0, |i| i + 1);
        let line = text[..at].matches('\n').count() + 1;
        let e = err(&text, PROGRAM);
        assert_eq!(
            (e.file.as_str(), e.line, e.key.as_str()),
            ("robot.bind.toml", line, *key),
            "{e}"
        );
        assert!(e.message.starts_with(msg), "wanted `{msg}`, got `{e}`");
        assert!(
            e.to_string()
                .starts_with(&format!("robot.bind.toml:{line}: `{key}`: ")),
            "{e}"
        );
    }
    // Not TOML at all: the line of the syntax error.
    let e = err(
        &GOOD.replacen("[sensors.bumper]", "[sensors.bumper", 1),
        PROGRAM,
    );
    assert_eq!(e.line, 14, "{e}");
    assert!(e.message.starts_with("not valid TOML"), "{e}");
    // A key the table must have.
    let e = err(
        &GOOD.replacen("topic = \"/bumper\"", "topc = \"/bumper\"", 1),
        PROGRAM,
    );
    // A misspelt key is reported as itself, not as the key it stands for.
    assert!(e.message.starts_with("unknown key"), "{e}");
    assert_eq!((e.line, e.key.as_str()), (15, "sensors.bumper.topc"), "{e}");
    let e = err(&GOOD.replacen("topic = \"/cmd_vel\"\n", "", 1), PROGRAM);
    assert_eq!(
        (e.line, e.key.as_str(), e.message.as_str()),
        (23, "externs.drive.topic", "is missing"),
        "{e}"
    );
    // An extern the binding leaves out.
    let e = err(GOOD.split("[externs.arm]").next().unwrap(), PROGRAM);
    assert_eq!(e.key, "externs.arm");
    assert!(e.message.starts_with("is missing"), "{e}");
    // A sync extern with a result cannot be a publication.
    let e = err(
        "[externs.speed]\ntopic = \"/s\"\ntype = \"std_msgs/msg/Float64\"\n",
        "extern fn speed() -> float; $A { let x = speed(); }",
    );
    assert_eq!((e.line, e.key.as_str()), (1, "externs.speed"), "{e}");
    assert!(e.message.contains("publishes and returns nothing"), "{e}");
}

proptest::proptest! {
    /// No text makes the binding parser panic: a binding file is user
    /// input, and its errors are values with a line.
    #[test]
    fn no_text_makes_the_parser_panic(cut in 0usize..1200, junk in "\\PC{0,12}", at in 0usize..1200) {
        let m = module(PROGRAM);
        let mut text = GOOD.to_owned();
        let at = at.min(text.len());
        let at = (0..=at).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
        text.insert_str(at, &junk);
        let cut = cut.min(text.len());
        let cut = (0..=cut).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
        if let Err(e) = Binding::parse(&text[..cut], "b.toml", &m) {
            proptest::prop_assert!(e.line >= 1 && e.line <= text.lines().count() + 1, "{e}");
        }
    }
}

/// Records map onto whole messages (or a nested part of one) by field
/// name, and back: a `Pose2D` sensor, a `Twist` event of two `Vector3`
/// records, a publishing extern that takes a record. A field the message
/// does not have, or a list, is an error at the key.
#[test]
fn records_map_onto_messages_by_field_name() {
    let program = "
        type Pose = { theta: float, x: float, y: float };
        type V = { x: float, z: float };
        type Motion = { linear: V, angular: V };
        sensor pose: Pose;
        sensor spin: V;
        extern fn drive(m: Motion);
        @Move (m: Motion);
        $Idle { wait 1s; }
        #@Move { join $Idle; }";
    let text = include_str!("fixtures/records.bind.toml");
    let b = Binding::parse(text, "robot.bind.toml", &module(program)).expect("parses");
    // Pose2D is x, y, theta on the wire; the record's order is theta, x, y.
    let mut pose = vec![0, 1, 0, 0];
    for x in [1.0f64, 2.0, 3.0] {
        pose.extend(x.to_le_bytes());
    }
    assert_eq!(
        b.sensors[0].codec.decode(&pose).unwrap(),
        [Value::record(vec![
            Value::Float(3.0),
            Value::Float(1.0),
            Value::Float(2.0)
        ])]
    );
    let v = |x: f64, z: f64| Value::record(vec![Value::Float(x), Value::Float(z)]);
    let all = twist([0.5, 0.0, -0.25, 0.0, 0.0, 1.5]);
    assert_eq!(b.sensors[1].codec.decode(&all).unwrap(), [v(0.0, 1.5)]);
    // A message decoded into a record, and a record encoded as a message.
    let got = b.events[0].codec.decode(&all).unwrap();
    assert_eq!(got, [Value::record(vec![v(0.5, -0.25), v(0.0, 1.5)])]);
    let back = b.publishes[0].codec.encode(&got).unwrap();
    assert_eq!(back, all, "y fields are zero, the rest round-trip");
    // A record field the message lacks; a list.
    let e = err(
        text,
        &program.replace(
            "type Pose = { theta: float, x: float, y: float };",
            "type Pose = { x: float, z: float };",
        ),
    );
    assert!(
        e.to_string()
            .contains("`geometry_msgs/msg/Pose2D` has no field `z`"),
        "{e}"
    );
    assert!(e.to_string().contains("sensors.pose"), "{e}");
    let e = err(
        &text.replace(
            "type = \"geometry_msgs/msg/Pose2D\"",
            "type = \"std_msgs/msg/Float64\"",
        ),
        &program.replace("sensor pose: Pose;", "sensor pose: [float; 3];"),
    );
    assert!(
        e.to_string()
            .contains("the message `std_msgs/msg/Float64` is std_msgs/msg/Float64, the program's value is [float; 3]"),
        "{e}"
    );
}

/// The keys of issue 30 (QoS, served services, actions both ways, sim
/// time) say what is wrong where, like every other key.
#[test]
fn qos_services_and_actions_name_their_mistakes() {
    let cases: &[(&str, &str, usize, &str, &str)] = &[
        (
            "[sensors.battery]\ntopic = \"/b\"\ntype = \"std_msgs/msg/Float64\"\nqos = \"fast\"\n",
            "sensor battery: float;",
            4,
            "sensors.battery.qos",
            "unknown QoS profile `fast`",
        ),
        (
            "[sensors.battery]\ntopic = \"/b\"\ntype = \"std_msgs/msg/Float64\"\nqos = { depth = 0 }\n",
            "sensor battery: float;",
            4,
            "sensors.battery.qos.depth",
            "must be 1 to 10000",
        ),
        (
            "[sensors.battery]\ntopic = \"/b\"\ntype = \"std_msgs/msg/Float64\"\nqos = { durability = \"forever\" }\n",
            "sensor battery: float;",
            4,
            "sensors.battery.qos.durability",
            "unknown durability `forever`",
        ),
        (
            "[services.Arm]\nservice = \"/arm\"\ntype = \"std_srvs/srv/SetBool\"\nreply = \"r\"\n",
            "@Arm(on_: bool); extern fn r(id: int, ok: bool, m: string);",
            1,
            "services.Arm",
            "the event's first value is the request's id",
        ),
        (
            "[services.Arm]\nservice = \"/arm\"\ntype = \"std_srvs/srv/SetBool\"\nreply = \"r\"\n",
            "@Arm(id: int, on_: bool); extern async fn r(id: int) -> bool;",
            4,
            "services.Arm.reply",
            "a reply extern is sync",
        ),
        (
            "[externs.go]\naction = \"/nav\"\ntype = \"nav2_msgs/action/NavigateToPose\"\n",
            "extern async fn go(x: float) -> bool;",
            3,
            "externs.go.type",
            "action type `nav2_msgs/action/NavigateToPose`: no definition",
        ),
        (
            "[session]\nprotocol = \"zenoh\"\nuse_sim_time = true\n",
            "",
            1,
            "session.use_sim_time",
            "needs protocol = \"ros2\"",
        ),
    ];
    for (text, program, line, key, msg) in cases {
        let e = err(text, program);
        assert_eq!((e.line, e.key.as_str()), (*line, *key), "{e}");
        assert!(e.message.contains(msg), "{e}");
    }
}
