"""`rpl debug` driven by an independent DAP client (dap.py): every
position and value checked against the run's JSONL trace."""

import json
import os
import pathlib
import subprocess
import tempfile

import pytest

from dap import Dap

ROOT = pathlib.Path(__file__).resolve().parents[2]
RPL = os.environ.get("RPL_BIN", str(ROOT / "target" / "debug" / "rpl"))


def trace(program, scenario=None):
    """The JSONL trace `rpl run` writes for `program`."""
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "t.jsonl"
        argv = [RPL, "run", program, "--quiet", "--trace", str(out)]
        if scenario:
            argv += ["--scenario", scenario]
        subprocess.run(argv, cwd=ROOT, check=True, capture_output=True)
        return [json.loads(l) for l in out.read_text().splitlines()]


def patrol_preemption():
    """The patrol's trace: the tick $Patrol is preempted, and the ticks it
    last woke before and first woke after."""
    records = trace("tests/debug/patrol.rpl")
    preempted = next(r["tick"] for r in records if r["kind"] == "state" and r.get("to") == "preempted")
    woke = [r["tick"] for r in records if r["kind"] == "state" and r["behaviour"] == "Patrol"
            and r.get("reason") == "woke"]
    return preempted, max(t for t in woke if t < preempted), min(t for t in woke if t > preempted)


def session(program, **launch):
    d = Dap([RPL, "debug"], cwd=ROOT)
    caps = d.ok("initialize", clientID="tests", adapterID="rpl", linesStartAt1=True)
    assert caps["supportsStepBack"] and caps["supportsConditionalBreakpoints"]
    d.event("initialized")
    d.ok("launch", program=program, **launch)
    return d


def start(d, **breakpoints):
    if "names" in breakpoints:
        d.ok("setFunctionBreakpoints", breakpoints=[{"name": n} for n in breakpoints["names"]])
    d.ok("configurationDone")
    return d.event("stopped")


def top(d, thread):
    frames = d.ok("stackTrace", threadId=thread)["stackFrames"]
    assert frames, f"thread {thread} has no frames"
    return frames[0]


def move(d, command, thread=1):
    d.ok(command, threadId=thread)
    return d.event("stopped")


def variables(d, frame, scope):
    scopes = d.ok("scopes", frameId=frame["id"])["scopes"]
    ref = next(s["variablesReference"] for s in scopes if s["name"] == scope)
    return {v["name"]: v for v in d.ok("variables", variablesReference=ref)["variables"]}


def test_case_study_break_step_into_read_and_step_back():
    program = "examples/elder_assistant.rpl"
    records = trace(program)
    low = next(r for r in records if r["kind"] == "event" and r["event"] == "BatteryLow")
    assert low["source"] == "detector"
    d = session(program)
    stop = start(d, names=["@BatteryLow"])
    assert stop["rplTick"] == 0, stop

    stop = move(d, "continue")
    assert stop["reason"] == "breakpoint" and "@BatteryLow" in stop["description"]
    assert stop["rplTick"] == low["tick"], (stop, low)
    f = top(d, stop["threadId"])
    assert (f["name"], f["line"]) == ("@BatteryLow.detector", 60)
    assert f["source"]["path"] == str(ROOT / program)
    sensors = variables(d, f, "Sensors")
    assert float(sensors["battery"]["value"]) == low["args"][0]
    events = variables(d, f, "Events of the tick")
    assert any('"BatteryLow"' in e["value"] for e in events.values())

    stop = move(d, "stepIn")
    assert top(d, stop["threadId"])["line"] == 172
    stop = move(d, "next")
    assert top(d, stop["threadId"])["line"] == 173
    stop = move(d, "stepIn")
    charging = stop["threadId"]
    assert charging != 1
    threads = {t["id"]: t["name"] for t in d.ok("threads")["threads"]}
    assert threads[charging].startswith("$BatteryCharging"), threads
    f = top(d, charging)
    assert (f["name"], f["line"]) == ("$BatteryCharging", 132)
    # The trace: $BatteryCharging joined and running in that tick.
    assert any(
        r["kind"] == "state" and r["behaviour"] == "BatteryCharging" and r["to"] == "running"
        and r["tick"] == stop["rplTick"]
        for r in records
    )
    battery = d.ok("evaluate", expression="battery", frameId=f["id"], context="watch")
    assert float(battery["result"]) == low["args"][0]
    assert d.ok("evaluate", expression="battery < 0.2", frameId=f["id"])["result"] == "true"
    bad = d.request("evaluate", expression="nope + 1", frameId=f["id"])
    assert not bad["success"] and "nothing is named `nope`" in bad["message"]

    stop = move(d, "stepBack", charging)
    assert stop["threadId"] == 1 and top(d, 1)["line"] == 173
    stop = move(d, "stepBack")
    assert top(d, 1)["line"] == 172
    stop = move(d, "stepBack")
    f = top(d, 1)
    assert (f["name"], f["line"]) == ("@BatteryLow.detector", 60)
    assert stop["rplTick"] == low["tick"]
    assert d.close() == 0


def test_breakpoints_in_an_imported_file_and_reverse_continue_across_a_preemption():
    program = "tests/debug/patrol.rpl"
    preempted, before, after = patrol_preemption()
    d = session(program)
    lib = ROOT / "tests/debug/lib/steps.rpl"
    r = d.ok("setBreakpoints", source={"path": str(lib)},
             breakpoints=[{"line": 3}, {"line": 1}, {"line": 0}, {"line": 10**9}])
    assert [b["verified"] for b in r["breakpoints"]] == [True, False, False, False]
    start(d, names=["$Siren"])
    stop = move(d, "continue")
    # The first hit: the first step, in the imported file, called from $Patrol.
    f = top(d, stop["threadId"])
    assert (f["name"], f["line"], f["source"]["path"]) == ("advance", 3, str(lib))
    assert variables(d, f, "Locals")["n"]["value"] == "0"
    # On to the alarm: $Siren's state changes, $Patrol is preempted.
    while True:
        stop = move(d, "continue")
        if "$Siren" in stop["description"]:
            break
    assert stop["rplTick"] == preempted
    # Back across the preemption: the patrol's last step before it.
    stop = move(d, "reverseContinue")
    assert stop["reason"] == "breakpoint" and stop["rplTick"] == before
    f = top(d, stop["threadId"])
    assert (f["name"], f["line"]) == ("advance", 3)
    laps_then = int(variables(d, f, "Locals")["n"]["value"])
    frames = d.ok("stackTrace", threadId=stop["threadId"])["stackFrames"]
    assert [x["name"] for x in frames] == ["advance", "$Patrol"]
    assert frames[1]["source"]["path"] == str(ROOT / program)
    # And forward across it: the first step after the preemption ended.
    d.ok("setFunctionBreakpoints", breakpoints=[])
    stop = move(d, "continue")
    assert stop["rplTick"] == after
    assert int(variables(d, top(d, stop["threadId"]), "Locals")["n"]["value"]) == laps_then + 1
    # A conditional breakpoint: only where it holds.
    d.ok("setBreakpoints", source={"path": str(lib)}, breakpoints=[{"line": 4, "condition": "next == 15"}])
    stop = move(d, "continue")
    f = top(d, stop["threadId"])
    assert f["line"] == 4 and variables(d, f, "Locals")["next"]["value"] == "15"
    # A tick breakpoint by time of day, and the tick step.
    d.ok("setFunctionBreakpoints", breakpoints=[{"name": "tick 190"}, {"name": "nope"}])
    d.ok("setBreakpoints", source={"path": str(lib)}, breakpoints=[])
    stop = move(d, "continue")
    assert stop["rplTick"] == 190 and "tick 190" in stop["description"]
    d.ok("rplStepTick", reverse=True)
    assert d.event("stopped")["rplTick"] == 189
    assert d.close() == 0


def test_a_move_steps_the_thread_it_names():
    program = "tests/debug/patrol.rpl"
    preempted, before, after = patrol_preemption()
    d = session(program)
    start(d, names=["$Siren"])
    stop = move(d, "continue")
    assert stop["rplTick"] == preempted and stop["threadId"] == 1
    threads = {t["name"].split(" ")[0]: t["id"] for t in d.ok("threads")["threads"]}
    patrol = threads["$Patrol"]
    # Stopped in the rule that joins $Siren: `next` in $Patrol's thread
    # goes to its next line, after the preemption.
    stop = move(d, "next", patrol)
    assert stop["threadId"] == patrol and stop["rplTick"] == after
    stop = move(d, "stepBack", patrol)
    assert stop["threadId"] == patrol and stop["rplTick"] == before
    assert d.close() == 0


def test_a_behaviour_breakpoint_stops_where_the_scheduler_changes_its_state():
    preempted, before, after = patrol_preemption()
    d = session("tests/debug/patrol.rpl")
    start(d, names=["$Patrol"])
    seen = []
    while True:
        stop = move(d, "continue")
        seen.append((stop["rplTick"], stop["description"]))
        if "preempted" in stop["description"] or "end of the run" in stop["description"]:
            break
    # Preempted with no instruction naming $Patrol: the next tick's start.
    assert stop["rplTick"] == preempted + 1 and stop["rplStep"] is None, seen
    assert "$Patrol preempted (preempted by Alarm)" in stop["description"]
    threads = {t["name"] for t in d.ok("threads")["threads"]}
    assert "$Patrol (preempted)" in threads
    # On: the preemption ends (the tick the trace says), again with no
    # instruction naming $Patrol; and back to where it began.
    ended = next(r["tick"] for r in trace("tests/debug/patrol.rpl")
                 if r["kind"] == "state" and r.get("reason") == "preemption ended")
    stop = move(d, "continue")
    assert stop["rplTick"] == ended + 1 and "preemption ended" in stop["description"], stop
    stop = move(d, "reverseContinue")
    assert stop["rplTick"] == preempted + 1 and "preempted by Alarm" in stop["description"], stop
    assert d.close() == 0


def test_misuse_is_answered_not_fatal():
    d = Dap([RPL, "debug"], cwd=ROOT)
    d.ok("initialize", adapterID="rpl")
    r = d.request("launch", program="no/such.rpl")
    assert not r["success"]
    r = d.request("launch")
    assert not r["success"] and "program" in r["message"]
    r = d.request("setBreakpoints", source={"path": "nowhere.rpl"}, breakpoints=[{"line": 0}, {"line": -5}, {}])
    assert r["success"] and not any(b["verified"] for b in r["body"]["breakpoints"])
    for bad in ["stackTrace", "scopes", "variables", "evaluate", "next", "stepBack", "rplStepTick"]:
        r = d.request(bad, threadId=-1, frameId=-7, variablesReference=10**12, expression="")
        assert r["type"] == "response", bad
    r = d.request("frobnicate")
    assert not r["success"] and "frobnicate" in r["message"]
    assert d.ok("threads")["threads"][0]["name"] == "rules"
    # A frame that is not JSON is skipped with a message, not fatal.
    d.proc.stdin.write(b"Content-Length: 3\r\n\r\nabc")
    d.proc.stdin.flush()
    assert "not JSON" in d.event("output")["output"]
    assert d.close() == 0


def test_a_record_file_debugs_as_its_program():
    with tempfile.TemporaryDirectory() as t:
        rec = pathlib.Path(t) / "run.jsonl"
        subprocess.run(
            [RPL, "run", "tests/debug/patrol.rpl", "--quiet", "--record", str(rec)],
            cwd=ROOT, check=True, capture_output=True,
        )
        d = Dap([RPL, "debug", str(rec), "--at", "95"], cwd=ROOT)
        d.ok("initialize", adapterID="rpl")
        d.ok("launch")
        d.ok("configurationDone")
        assert d.event("stopped")["rplTick"] == 95
        stop = move(d, "stepIn")
        assert stop["rplTick"] == 95
        assert top(d, stop["threadId"])["name"] == "$Patrol"
        assert d.close() == 0
