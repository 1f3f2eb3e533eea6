"""Closed loop: RPL drives a simulated differential-drive robot to a goal
around a box, and the simulation feeds back odometry and the bumper."""

import math
import pathlib
import re

import pytest
import rpl
from diffdrive import Box, DiffDrive

ROOT = pathlib.Path(__file__).resolve().parents[2]
PROGRAM = ROOT / "examples" / "python" / "diffdrive.rpl"
PERIOD = 0.01  # seconds: the VM's period and the simulation's step


def drive_to(goal, obstacles, seconds=60.0, record=False):
    robot = DiffDrive(obstacles)
    program = rpl.compile_file(PROGRAM)
    vm = rpl.Vm(program, {"drive": robot.drive}, period="10ms", record=record)
    vm.set("odom", robot.odom())
    vm.set("bumper", False)
    vm.emit("Go", *goal)
    trace = []
    for _ in range(int(seconds / PERIOD)):
        report = vm.tick()
        trace.extend(report.records)
        if vm.state("Drive") == "finished":
            break
        robot.step(PERIOD)
        vm.set("odom", robot.odom())
        vm.set("bumper", robot.bumper())
    return robot, vm, trace


def test_it_drives_to_an_open_goal_without_bumping():
    robot, vm, trace = drive_to((2.0, 1.0), [])
    assert vm.state("Drive") == "finished"
    assert math.hypot(robot.pose.x - 2.0, robot.pose.y - 1.0) < 0.05
    assert vm.global_("bumps") == 0
    assert vm.global_("phase") == "Arrived"
    assert not any(r["kind"] == "event" and r["event"] == "Bump" for r in trace)


def test_it_backs_off_a_box_and_still_arrives():
    box = Box(0.9, -0.3, 1.3, 0.3)
    robot, vm, trace = drive_to((2.5, 0.0), [box])
    assert vm.state("Drive") == "finished", "it reached the goal"
    assert math.hypot(robot.pose.x - 2.5, robot.pose.y) < 0.05
    bumps = vm.global_("bumps")
    assert bumps >= 1
    # The robot never went into the box.
    assert all(box.distance(x, y) >= DiffDrive.RADIUS - 1e-9 for x, y in robot.path)
    # Every bump is an event, and each one preempted `$Drive` for
    # `$BackOff` (a `>>` over the wheels), which then ran to its end.
    # A bump while `$BackOff` is still at it is dropped, and traced so.
    events = [r for r in trace if r["kind"] == "event" and r["event"] == "Bump"]
    actions = [r["action"] for r in trace if r["kind"] == "rule" and r["event"] == "Bump"]
    assert actions.count("activated") == bumps
    assert len(events) == bumps + actions.count("ignored_live")
    states = [(r["behaviour"], r["to"]) for r in trace if r["kind"] == "state"]
    assert states.count(("Drive", "preempted")) == bumps
    assert states.count(("BackOff", "finished")) == bumps
    assert vm.global_("phase") == "Arrived"
    lines = rpl.logs(trace)
    m = re.fullmatch(r"arrived at \((-?[0-9.]+), (-?[0-9.]+)\) after (\d+) bumps", lines[-1])
    assert m and math.hypot(float(m[1]) - 2.5, float(m[2])) < 0.06 and int(m[3]) == bumps
    assert sum(line.startswith("bump ") for line in lines) == bumps


def test_the_closed_loop_is_deterministic_and_replays():
    box = Box(0.9, -0.3, 1.3, 0.3)
    _, vm1, trace1 = drive_to((2.5, 0.0), [box], record=True)
    _, _, trace2 = drive_to((2.5, 0.0), [box])
    assert trace1 == trace2
    # The record holds what Python gave (odometry, bumper, what `drive`
    # returned): replayed without the simulation, the trace is the same.
    program = rpl.compile_file(PROGRAM)
    ticks, records = rpl.replay(program, vm1.recording())
    assert records == len(trace1)
    assert ticks == vm1.tick_number


@pytest.mark.parametrize("goal", [(1.0, -1.0), (-1.5, 0.5)])
def test_it_turns_around_for_goals_behind_or_beside(goal):
    robot, vm, _ = drive_to(goal, [])
    assert vm.state("Drive") == "finished"
    assert math.hypot(robot.pose.x - goal[0], robot.pose.y - goal[1]) < 0.05
