"""An rcl_action client of example_interfaces/action/Fibonacci on
`/fibonacci` over Cyclone DDS, named and typed as rmw_cyclonedds_cpp does
(see dds_peer.py), against an action RPL serves.

Usage: dds_action_client.py
Prints `ready`; waits for the server's send_goal reader; sends goal 1
(order 5) and follows it to its result; sends goal 2 (order 30), cancels it
after two feedback messages and asks for its result; prints one JSON line:
per goal whether it was accepted, its feedback, the cancel's return code,
the statuses the status topic gave it, and its final status and sequence."""

import json
import time
import uuid as uuidlib

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.core import Qos, Policy
from cyclonedds.util import duration

from dds_peer import FIB, struct

GUID = 0x0A0B0C0D0E0F1011


def main():
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(100))
    latched = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    dp = DomainParticipant(0)
    A = "example_interfaces::action::dds_::Fibonacci"
    parts = {
        "send_goal": (f"{FIB}_SendGoal", f"{A}_SendGoal"),
        "get_result": (f"{FIB}_GetResult", f"{A}_GetResult"),
        "cancel_goal": ("action_msgs/msg/CancelGoal", "action_msgs::srv::dds_::CancelGoal"),
    }
    req_w, resp_r, Req = {}, {}, {}
    for leaf, (ros, dds) in parts.items():
        Req[leaf] = struct(f"{ros}_Request", f"{dds}_Request_", header=True)
        Resp = struct(f"{ros}_Response", f"{dds}_Response_", header=True)
        name = f"fibonacci/_action/{leaf}"
        req_w[leaf] = DataWriter(dp, Topic(dp, f"rq/{name}Request", Req[leaf], qos=qos), qos=qos)
        resp_r[leaf] = DataReader(dp, Topic(dp, f"rr/{name}Reply", Resp, qos=qos), qos=qos)
    Feedback = struct(f"{FIB}_FeedbackMessage", f"{A}_FeedbackMessage_")
    feedback_r = DataReader(dp, Topic(dp, "rt/fibonacci/_action/feedback", Feedback, qos=qos), qos=qos)
    StatusArray = struct("action_msgs/msg/GoalStatusArray")
    status_r = DataReader(dp, Topic(dp, "rt/fibonacci/_action/status", StatusArray, qos=latched), qos=latched)
    UUID = struct("unique_identifier_msgs/msg/UUID")
    GoalInfo = struct("action_msgs/msg/GoalInfo")
    Time = struct("builtin_interfaces/msg/Time")
    print("ready", flush=True)

    seq = [0]
    goals = []

    def pump(deadline=0.05):
        """Takes what came: feedback and statuses into their goals."""
        end = time.time() + deadline
        while time.time() < end:
            for f in feedback_r.take(N=100):
                for g in goals:
                    if bytes(f.goal_id.uuid) == g["id"]:
                        g["feedback"].append(list(f.sequence))
            for a in status_r.take(N=10):
                for st in a.status_list:
                    for g in goals:
                        if bytes(st.goal_info.goal_id.uuid) == g["id"] and (not g["statuses"] or g["statuses"][-1] != st.status):
                            g["statuses"].append(st.status)
            time.sleep(0.005)

    def call(leaf, timeout=10.0, **fields):
        seq[0] += 1
        req_w[leaf].write(Req[leaf](guid=GUID, seq=seq[0], **fields))
        end = time.time() + timeout
        while time.time() < end:
            for r in resp_r[leaf].take(N=10):
                if r.guid == GUID and r.seq == seq[0]:
                    return r
            pump(0.01)
        return None

    def send(order):
        u = uuidlib.uuid4().bytes
        g = {"id": u, "order": order, "feedback": [], "statuses": [], "accepted": None, "cancel_code": None}
        goals.append(g)
        r = call("send_goal", goal_id=UUID(uuid=list(u)), order=order)
        g["accepted"] = None if r is None else bool(r.accepted)
        return g

    def result(g):
        r = call("get_result", timeout=20.0, goal_id=UUID(uuid=list(g["id"])))
        if r is not None:
            g["status"], g["sequence"] = r.status, list(r.sequence)
        pump(0.2)

    # The server is up once its send_goal reader is discovered.
    end = time.time() + 20
    while time.time() < end:
        if req_w["send_goal"].get_matched_subscriptions():
            break
        time.sleep(0.05)
    time.sleep(0.2)
    g1 = send(5)
    result(g1)
    g2 = send(30)
    end = time.time() + 10
    while len(g2["feedback"]) < 2 and time.time() < end:
        pump(0.02)
    c = call("cancel_goal", goal_info=GoalInfo(goal_id=UUID(uuid=list(g2["id"])), stamp=Time(sec=0, nanosec=0)))
    g2["cancel_code"] = None if c is None else c.return_code
    result(g2)
    for g in goals:
        g["id"] = list(g["id"])
    print(json.dumps({"goals": goals}), flush=True)


if __name__ == "__main__":
    main()
