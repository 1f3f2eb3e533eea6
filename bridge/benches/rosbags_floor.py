"""rosbags' CDR on the bench's Twist and LaserScan payloads: the floor
for bridge/benches/codec.rs, which runs this with the payloads' folder.
Prints one line per row: name, ns per message (best of 5 timeit runs)."""

import sys
import timeit
from pathlib import Path

from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)


def row(name, typ, payload):
    msg = TS.deserialize_cdr(payload, typ)
    assert TS.serialize_cdr(msg, typ) == payload, f"{typ} does not round-trip"
    for what, fn in (
        ("decode", lambda: TS.deserialize_cdr(payload, typ)),
        ("encode", lambda: TS.serialize_cdr(msg, typ)),
    ):
        n = 20000 if len(payload) < 1000 else 5000
        best = min(timeit.repeat(fn, number=n, repeat=5)) / n
        print(f"rosbags {name}/{what}: {best * 1e9:.0f} ns")


def main():
    d = Path(sys.argv[1])
    row("twist", "geometry_msgs/msg/Twist", (d / "twist.cdr").read_bytes())
    row("laserscan_720", "sensor_msgs/msg/LaserScan", (d / "scan.cdr").read_bytes())


main()
