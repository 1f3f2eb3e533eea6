"""Robot logs for RPL's MCAP tests, written and read with the independent
`mcap` package; messages serialized by rosbags (CDR, ROS 2 Jazzy types).

  bag.py write OUT.mcap   a 10 s patrol log: /go, /bumper, /battery, /tf
  bag.py read TRACE.mcap  one JSON line: channels, schemas, messages"""

import json
import sys

from mcap.reader import make_reader
from mcap.writer import Writer
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000  # 2023-11-14 22:13:20 UTC


def write(path):
    types = {
        "/go": "geometry_msgs/msg/Twist",
        "/bumper": "std_msgs/msg/Bool",
        "/battery": "std_msgs/msg/Float64",
        "/tf_static": "std_msgs/msg/String",
    }
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="rpl-test")
        chans = {}
        for topic, ty in types.items():
            s = w.register_schema(name=ty, encoding="ros2msg", data=TS.generate_msgdef(ty)[0].encode())
            chans[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=s)

        def put(t_s, topic, msg):
            data = bytes(TS.serialize_cdr(msg, types[topic]))
            t = T0 + int(t_s * 1e9)
            w.add_message(chans[topic], log_time=t, data=data, publish_time=t)

        Twist = TS.types["geometry_msgs/msg/Twist"]
        Vector3 = TS.types["geometry_msgs/msg/Vector3"]
        Bool = TS.types["std_msgs/msg/Bool"]
        Float64 = TS.types["std_msgs/msg/Float64"]
        String = TS.types["std_msgs/msg/String"]
        put(0.0, "/battery", Float64(data=0.9))
        put(0.5, "/go", Twist(linear=Vector3(x=0.4, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0)))
        put(1.0, "/tf_static", String(data="map->odom"))
        put(3.0, "/bumper", Bool(data=True))
        put(3.2, "/bumper", Bool(data=False))
        put(6.0, "/battery", Float64(data=0.15))
        put(10.0, "/battery", Float64(data=0.95))
        w.finish()


def read(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        schemas = {s.name: (s.encoding, json.loads(s.data)) for s in summary.schemas.values()}
        messages = []
        for schema, channel, message in r.iter_messages():
            messages.append([channel.topic, channel.message_encoding, message.log_time, json.loads(message.data)])
    print(json.dumps({"schemas": schemas, "messages": messages}))


if __name__ == "__main__":
    {"write": write, "read": read}[sys.argv[1]](sys.argv[2])
