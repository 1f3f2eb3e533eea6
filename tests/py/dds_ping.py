"""Round trips over Cyclone DDS (the cyclonedds Python binding), for
bridge/benches/dds.rs: std_msgs/msg/Int64 as ROS 2 names it on DDS.

Usage: dds_ping.py pong         echo rt/x onto rt/act until stdin closes
       dds_ping.py ping N       send N values on rt/x, one at a time, each
                                after the last came back on rt/act; print
                                the round trips (µs) as one JSON array
The floor is `pong` echoing; RPL's row is RPL echoing, timed by the same
`ping`."""

import json
import sys
import threading
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, ViewState, InstanceState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
import cyclonedds.idl.types as t
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Int64(IdlStruct, typename="std_msgs::msg::dds_::Int64_"):
    data: t.int64


def endpoints():
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
    dp = DomainParticipant(0)
    x = Topic(dp, "rt/x", Int64, qos=qos)
    act = Topic(dp, "rt/act", Int64, qos=qos)
    return dp, x, act, qos


def pong():
    dp, x, act, qos = endpoints()
    r = DataReader(dp, x, qos=qos)
    w = DataWriter(dp, act, qos=qos)
    ws = WaitSet(dp)
    ws.attach(ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any))
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    print("ready", flush=True)
    while not stop.is_set():
        ws.wait(duration(milliseconds=100))
        for s in r.take(N=100):
            # A writer that leaves sends an invalid sample (no data).
            if isinstance(s, Int64):
                w.write(Int64(data=s.data))


def ping(n):
    dp, x, act, qos = endpoints()
    w = DataWriter(dp, x, qos=qos)
    r = DataReader(dp, act, qos=qos)
    ws = WaitSet(dp)
    ws.attach(ReadCondition(r, SampleState.Any | ViewState.Any | InstanceState.Any))
    # Wait for the echo to be matched both ways: values until one returns.
    deadline = time.time() + 30
    v, back = -1, False
    while time.time() < deadline and not back:
        v -= 1
        w.write(Int64(data=v))
        ws.wait(duration(milliseconds=50))
        back = any(isinstance(s, Int64) and s.data == v for s in r.take(N=100))
    rtts = []
    for i in range(1, n + 1):
        t0 = time.perf_counter_ns()
        w.write(Int64(data=i))
        got = False
        while not got:
            if ws.wait(duration(seconds=2)) == 0:
                break
            got = any(isinstance(s, Int64) and s.data == i for s in r.take(N=100))
        if got:
            rtts.append((time.perf_counter_ns() - t0) / 1000)
    print(json.dumps(rtts), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "pong":
        pong()
    else:
        ping(int(sys.argv[2]))
