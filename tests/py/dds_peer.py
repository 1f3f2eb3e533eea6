"""A ROS 2 node on Cyclone DDS, as rmw_cyclonedds_cpp makes one, for RPL's
DDS transport: the cyclonedds Python binding (the same Cyclone C library),
with IDL types built from rosbags' Jazzy definitions (no ROS files).

Topics are `rt/<name>` of type `pkg::msg::dds_::Name_`; services are
`rq/<name>Request` and `rr/<name>Reply` of `pkg::srv::dds_::Name_Request_`
and `_Response_`, each sample led by rmw_cyclonedds's request header
(`uint64 guid`, `int64 seq`).

Usage: dds_peer.py
Prints `ready`, then: serves std_srvs/Trigger on `/dock`; publishes
sensor_msgs/BatteryState (percentage 0.1) on /battery_state until RPL's
geometry_msgs/Twist on /cmd_vel says it saw it; calls RPL's `/arm`
(std_srvs/SetBool, data true) until answered; prints one JSON line."""

import json
import sys
import time
import types as pytypes
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
import cyclonedds.idl.types as t
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.core import Qos, Policy
from cyclonedds.util import duration
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

TS = get_typestore(Stores.ROS2_JAZZY)
PRIM = {
    "bool": bool, "byte": t.uint8, "char": t.uint8, "int8": t.int8, "uint8": t.uint8,
    "int16": t.int16, "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32,
    "int64": t.int64, "uint64": t.uint64, "float32": t.float32, "float64": t.float64,
    "string": str,
}
CLASSES = {}


def dds_type(ros_name, suffix=""):
    pkg, kind, name = ros_name.split("/")
    return f"{pkg}::{kind}::dds_::{name}{suffix}_"


def idl(desc):
    kind, rest = desc
    if kind == Nodetype.BASE:
        name, bound = rest
        if name == "string" and bound:
            return t.bounded_str[bound]
        return PRIM[name]
    if kind == Nodetype.NAME:
        return struct(rest)
    sub, n = rest
    if kind == Nodetype.ARRAY:
        return t.array[idl(sub), n]
    return t.sequence[idl(sub), n] if n else t.sequence[idl(sub)]


def build(cls_name, typename, fields):
    ann = {fname: ftype for fname, ftype in fields}
    ns = {"__annotations__": ann}
    cls = pytypes.new_class(cls_name, (IdlStruct,), {"typename": typename}, lambda d: d.update(ns))
    return dataclass(cls)


def struct(ros_name, typename=None, header=False):
    """The IDL struct of a ROS message, as rosidl generates it; with
    `header`, rmw_cyclonedds's request header leads it."""
    key = (ros_name, typename, header)
    if key in CLASSES:
        return CLASSES[key]
    fields = [(n, idl(d)) for n, d in TS.fielddefs[ros_name][1]]
    if header:
        fields = [("guid", t.uint64), ("seq", t.int64)] + fields
    cls = build(ros_name.split("/")[-1] + ("H" if header else ""), typename or dds_type(ros_name), fields)
    CLASSES[key] = cls
    return cls


def service(ros_srv, request_fields, response_fields):
    """Request and response structs of a service, with the header."""
    req = build("Req", dds_type(ros_srv, "_Request"), [("guid", t.uint64), ("seq", t.int64)] + request_fields)
    resp = build("Resp", dds_type(ros_srv, "_Response"), [("guid", t.uint64), ("seq", t.int64)] + response_fields)
    return req, resp


def main():
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
    dp = DomainParticipant(0)
    Battery = struct("sensor_msgs/msg/BatteryState")
    Twist = struct("geometry_msgs/msg/Twist")
    battery_w = DataWriter(dp, Topic(dp, "rt/battery_state", Battery, qos=qos), qos=qos)
    twist_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist, qos=qos), qos=qos)
    # /dock: a Trigger that RPL calls (this side serves it).
    TrigReq, TrigResp = service("std_srvs/srv/Trigger", [("structure_needs_at_least_one_member", t.uint8)], [("success", bool), ("message", str)])
    dock_r = DataReader(dp, Topic(dp, "rq/dockRequest", TrigReq, qos=qos), qos=qos)
    dock_w = DataWriter(dp, Topic(dp, "rr/dockReply", TrigResp, qos=qos), qos=qos)
    # /arm: a SetBool that RPL serves (this side calls it).
    SbReq, SbResp = service("std_srvs/srv/SetBool", [("data", bool)], [("success", bool), ("message", str)])
    arm_w = DataWriter(dp, Topic(dp, "rq/armRequest", SbReq, qos=qos), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rr/armReply", SbResp, qos=qos), qos=qos)
    print("ready", flush=True)

    Header = struct("std_msgs/msg/Header")
    Time = struct("builtin_interfaces/msg/Time")
    out = {"twists": [], "dock": [], "arm": None}
    my_guid, seq = 0x1122334455667788, 0
    deadline = time.time() + 40
    while time.time() < deadline and not (out["twists"] and out["arm"] is not None and out["dock"]):
        b = Battery(
            header=Header(stamp=Time(sec=12, nanosec=500_000_000), frame_id="base"),
            voltage=11.5, temperature=30.0, current=-1.0, charge=1.0, capacity=2.0,
            design_capacity=2.5, percentage=0.1, power_supply_status=2,
            power_supply_health=1, power_supply_technology=3, present=True,
            cell_voltage=[3.8, 3.9, 3.85], cell_temperature=[], location="slot0", serial_number="SN-1",
        )
        battery_w.write(b)
        for s in twist_r.take(N=10):
            out["twists"].append([s.linear.x, s.linear.y, s.angular.z])
        for r in dock_r.take(N=10):
            out["dock"].append({"guid": r.guid, "seq": r.seq})
            dock_w.write(TrigResp(guid=r.guid, seq=r.seq, success=True, message="docked"))
        if out["arm"] is None:
            seq += 1
            arm_w.write(SbReq(guid=my_guid, seq=seq, data=True))
            time.sleep(0.05)
            for r in arm_r.take(N=10):
                if r.guid == my_guid:
                    out["arm"] = {"seq": r.seq, "success": r.success, "message": r.message}
        time.sleep(0.05)
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
