"""The rest of a ROS 2 graph over Cyclone DDS, for RPL's DDS transport: a
simulator's /clock, /rosout, a control topic, and a server that comes up
late (named and typed as rmw_cyclonedds_cpp does; see dds_peer.py).

Usage: dds_extras.py
Prints `ready`, then publishes rosgraph_msgs/Clock on rt/clock from 1000.25 s
in 10 ms steps, 2 ms apart in wall time; reads rcl_interfaces/Log on
rt/rosout and std_msgs/String notices on rt/notices; after 1.5 s starts
serving std_srvs/Trigger on `/late`. Once RPL logged the late answer and
sent a cancel notice, prints one JSON line and exits."""

import json
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.core import Qos, Policy
from cyclonedds.util import duration

from dds_peer import service, struct
import cyclonedds.idl.types as t


def main():
    reliable = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
    rosout_qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1000))
    clock_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1))
    dp = DomainParticipant(0)
    Clock = struct("rosgraph_msgs/msg/Clock")
    Time = struct("builtin_interfaces/msg/Time")
    Log = struct("rcl_interfaces/msg/Log")
    String = struct("std_msgs/msg/String")
    clock_w = DataWriter(dp, Topic(dp, "rt/clock", Clock, qos=clock_qos), qos=clock_qos)
    rosout_r = DataReader(dp, Topic(dp, "rt/rosout", Log, qos=rosout_qos), qos=rosout_qos)
    notices_r = DataReader(dp, Topic(dp, "rt/notices", String, qos=reliable), qos=reliable)
    TrigReq, TrigResp = service("std_srvs/srv/Trigger", [("structure_needs_at_least_one_member", t.uint8)], [("success", bool), ("message", str)])
    print("ready", flush=True)
    out = {"rosout": [], "notices": [], "late": 0}
    late_r = late_w = None
    start = time.time()
    sim_ns = 1_000_250_000_000
    while time.time() < start + 40:
        clock_w.write(Clock(clock=Time(sec=sim_ns // 1_000_000_000, nanosec=sim_ns % 1_000_000_000)))
        sim_ns += 10_000_000
        if late_r is None and time.time() > start + 1.5:
            late_r = DataReader(dp, Topic(dp, "rq/lateRequest", TrigReq, qos=reliable), qos=reliable)
            late_w = DataWriter(dp, Topic(dp, "rr/lateReply", TrigResp, qos=reliable), qos=reliable)
        if late_r is not None:
            for r in late_r.take(N=10):
                out["late"] += 1
                late_w.write(TrigResp(guid=r.guid, seq=r.seq, success=True, message="late"))
        for m in rosout_r.take(N=100):
            out["rosout"].append({"name": m.name, "level": m.level, "msg": m.msg})
        for n in notices_r.take(N=10):
            out["notices"].append(json.loads(n.data))
        if any("late answered" in m["msg"] for m in out["rosout"]) and out["notices"]:
            break
        time.sleep(0.002)
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
