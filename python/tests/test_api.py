"""The `rpl` module's API: programs and diagnostics, values both ways by
their RPL types, host functions, async calls, and every misuse a host can
make, each with a clear exception (never a crash)."""

import dataclasses
import datetime
import json
import os
import pathlib
import subprocess

import pytest
import rpl

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
API = (HERE / "api.rpl").read_text()


def api_vm(**kw):
    program = rpl.compile(API, "api.rpl")
    calls = []

    def add(a, b):
        calls.append(("add", a, b))
        return a + b

    def mirror(p):
        calls.append(("mirror", p))
        return {"x": -p["x"], "y": -p["y"]}

    def greet(name):
        return "hello " + name

    externs = {"add": add, "mirror": mirror, "greet": greet}
    externs.update(kw.pop("externs", {}))
    return rpl.Vm(program, externs, **kw), calls


def start(vm, **sensors):
    values = {
        "speed": 0.5, "count": 3, "armed": True, "label": "dock", "timeout": 1500,
        "mode": "Busy", "goal": {"x": 1.0, "y": 2.0}, "route": [],
    }
    values.update(sensors)
    for k, v in values.items():
        vm.set(k, v)


# Programs and diagnostics.

def test_a_compile_error_is_an_exception_with_diagnostics():
    with pytest.raises(rpl.CompileError) as e:
        rpl.compile("sensor s: float;\nvar x: int = s + ;\n", "bad.rpl")
    d = e.value.diagnostics[0]
    assert isinstance(d, rpl.Diagnostic)
    assert d.severity == "error" and d.code.startswith("E")
    assert (d.file, d.line) == ("bad.rpl", 2) and d.column > 1
    assert d.code in d.rendered and "bad.rpl:2:" in d.rendered
    assert "bad.rpl:2:" in str(e.value)


def test_a_type_error_names_the_rpl_types():
    with pytest.raises(rpl.CompileError) as e:
        rpl.compile('var x: int = "five";', "t.rpl")
    d = e.value.diagnostics[0]
    assert "int" in d.message and "string" in d.message, d.message


def test_check_gives_warnings_without_raising():
    diags = rpl.check(API, "api.rpl")
    assert diags and all(d.severity == "warning" for d in diags)
    assert "W0603" in {d.code for d in diags}
    assert any("waited" in d.message for d in diags)
    assert [d.code for d in rpl.compile(API, "api.rpl").warnings] == [d.code for d in diags]


def test_a_file_compiles_with_its_imports_and_a_text_refuses_them():
    main = ROOT / "tests" / "programs" / "ok" / "imports.rpl"
    p = rpl.compile_file(main, import_root=ROOT / "tests" / "programs")
    assert "Tick" in p.events
    with pytest.raises(rpl.CompileError, match="outside the import root"):
        rpl.compile_file(main)
    with pytest.raises(rpl.CompileError) as e:
        rpl.compile('import "geometry.rpl";', "main.rpl")
    assert e.value.diagnostics[0].code == "E0113"
    with pytest.raises(OSError):
        rpl.compile_file(HERE / "no-such-file.rpl")


def test_bytecode_round_trips_and_bad_bytes_are_refused():
    p = rpl.compile(API, "api.rpl")
    q = rpl.load(p.to_bytes())
    assert q.sensors == p.sensors and ("walk_to", True) in q.externs
    assert ("goal", "Point") in q.sensors and ("route", "[Point; 4]") in q.sensors
    with pytest.raises(rpl.LoadError):
        rpl.load(b"RPLC not really")
    with pytest.raises(rpl.LoadError):
        rpl.load(p.to_bytes()[:-7])


# Values, both ways.

def test_sensors_take_python_values_by_their_rpl_types():
    @dataclasses.dataclass
    class Point:
        x: float
        y: float

    vm, calls = api_vm()
    start(vm, timeout=datetime.timedelta(seconds=2, microseconds=5), mode="Mode.Busy",
          goal=Point(3.0, 4.0), route=[{"x": 1, "y": 2}, Point(5.0, 6.0)])
    vm.emit("Go", 7, {"x": 1.5, "y": -2.0})
    vm.tick()
    assert vm.sensor("goal") == {"x": 3.0, "y": 4.0}
    assert vm.sensor("mode") == "Busy"
    # Every scalar reads back as the Python type it came in as.
    assert vm.sensor("armed") is True and vm.sensor("speed") == 0.5
    assert vm.sensor("count") == 3 and type(vm.sensor("count")) is int
    assert vm.sensor("label") == "dock" and vm.sensor("timeout") == 2_000_005
    vm.set("armed", False)
    vm.tick()
    assert vm.sensor("armed") is False
    assert vm.global_("total") == 7
    assert vm.global_("last") == {"x": -1.5, "y": 2.0}
    assert vm.global_("out") == "hello dock"
    assert vm.global_("m") == "Busy"
    assert vm.global_("seen") == [{"x": 1.0, "y": 2.0}, {"x": 5.0, "y": 6.0}]
    assert vm.global_("waited") == 2_000_005
    assert calls == [("add", 0, 7), ("mirror", {"x": 1.5, "y": -2.0})]
    assert vm.state("Handle") == "finished"


@pytest.mark.parametrize("name, value, error, text", [
    ("speed", "fast", TypeError, "sensor speed is a float, not a str"),
    ("count", 2.5, TypeError, "sensor count is a int, not a float"),
    ("count", True, TypeError, "not a bool"),
    ("count", 2**70, ValueError, "does not fit an int"),
    ("armed", 1, TypeError, "sensor armed is a bool, not a int"),
    ("mode", "Asleep", ValueError, "Mode has no variant \"Asleep\" (it has Idle, Busy)"),
    ("mode", 5, ValueError, "Mode has 2 variants"),
    ("goal", {"x": 1.0}, ValueError, "has no field \"y\""),
    ("goal", {"x": 1.0, "y": 2.0, "z": 0.0}, ValueError, "Point has no field \"z\""),
    ("goal", {"x": 1.0, "y": "up"}, TypeError, "sensor goal.y is a float, not a str"),
    ("goal", 4, TypeError, "sensor goal is a Point"),
    ("route", [{"x": 0, "y": 0}] * 5, ValueError, "at most 4 items"),
    ("route", "abc", TypeError, "sensor route is a [Point; 4], not a str"),
    ("timeout", "1s", TypeError, "sensor timeout is a duration"),
    ("nothing", 1, KeyError, "no sensor \"nothing\""),
])
def test_a_value_that_does_not_fit_is_refused_where_it_is_given(name, value, error, text):
    vm, _ = api_vm()
    with pytest.raises(error) as e:
        vm.set(name, value)
    assert text in str(e.value)
    vm.tick()  # nothing was staged: the VM goes on


def test_events_check_their_values():
    vm, _ = api_vm()
    with pytest.raises(TypeError, match="event Go takes 2 value"):
        vm.emit("Go", 1)
    with pytest.raises(TypeError, match="Go.n is a int"):
        vm.emit("Go", "one", {"x": 0.0, "y": 0.0})
    with pytest.raises(KeyError, match="no event \"Stop\""):
        vm.emit("Stop")


# Host functions.

def test_a_host_function_that_raises_faults_its_behaviour_only():
    def add(a, b):
        raise RuntimeError("the adder is broken")

    vm, _ = api_vm(externs={"add": add})
    start(vm)
    vm.emit("Go", 1, {"x": 0.0, "y": 0.0})
    vm.emit("Walk")
    r = vm.tick()
    faults = [x for x in r.records if x["kind"] == "fault"]
    assert len(faults) == 1 and faults[0]["behaviour"] == "Handle"
    assert "add raised RuntimeError: the adder is broken" in faults[0]["message"]
    assert vm.state("Handle") == "faulted"
    assert vm.state("Walker") == "waiting", "the other behaviour goes on"


def test_a_host_function_returning_the_wrong_type_faults_with_rpl_names():
    vm, _ = api_vm(externs={"greet": lambda name: 42})
    start(vm)
    vm.emit("Go", 1, {"x": 0.0, "y": 0.0})
    r = vm.tick()
    (fault,) = [x for x in r.records if x["kind"] == "fault"]
    assert "the result of greet is a string, not a int" in fault["message"]


def test_linking_checks_the_callables_against_the_program():
    p = rpl.compile(API, "api.rpl")
    with pytest.raises(rpl.LinkError, match="add"):
        rpl.Vm(p, {"mirror": lambda p: p, "greet": str})
    with pytest.raises(rpl.LinkError, match="walk_to is an async extern"):
        rpl.Vm(p, {"walk_to": lambda p, s: True}, allow_missing=True)
    with pytest.raises(rpl.LinkError, match="declares no extern \"fly\""):
        rpl.Vm(p, {"fly": print}, allow_missing=True)
    with pytest.raises(TypeError, match="not callable"):
        rpl.Vm(p, {"add": 3}, allow_missing=True)
    rpl.Vm(p, allow_missing=True)  # every missing extern returns its zero


def test_the_configuration_is_checked():
    p = rpl.compile(API, "api.rpl")
    with pytest.raises(ValueError, match="unknown key \"stack\""):
        rpl.Vm(p, allow_missing=True, limits={"stack": 3})
    with pytest.raises(ValueError, match="not a duration"):
        rpl.Vm(p, allow_missing=True, period="fast")
    with pytest.raises(ValueError, match="not a time of day"):
        rpl.Vm(p, allow_missing=True, start="25:00")
    with pytest.raises(ValueError, match="trace"):
        rpl.Vm(p, allow_missing=True, trace="all")
    # A limit holds: one thread is too few for this program's behaviours.
    with pytest.raises(rpl.LinkError, match="thread"):
        rpl.Vm(p, allow_missing=True, limits={"threads": 1})


def test_start_and_period_set_the_clock():
    p = rpl.compile("@T every 1s; var seen_at: string = \"\"; #@T { seen_at = time_of_day(clock()); }", "c.rpl")
    vm = rpl.Vm(p, period="100ms", start="08:30")
    for _ in range(11):
        vm.tick()
    assert vm.global_("seen_at") == "08:30:01"
    assert vm.tick_number == 11


# Async calls.

def test_async_calls_are_completed_and_failed_from_python():
    vm, _ = api_vm()
    start(vm)
    vm.emit("Walk")
    vm.emit("Walk")
    r = vm.tick()
    assert [c.name for c in r.calls] == ["walk_to", "walk_to"]
    a, b = r.calls
    assert a.args == ({"x": 1.0, "y": 2.0}, "dock")
    assert {a.behaviour, b.behaviour} == {"Walker#0", "Walker#1"}
    vm.complete(a.ticket, True)
    vm.fail(b.ticket, "blocked by a door")
    r = vm.tick()
    assert vm.global_("total") == 100
    (fault,) = [x for x in r.records if x["kind"] == "fault"]
    assert "blocked by a door" in fault["message"]
    # A ticket is completed once.
    with pytest.raises(rpl.HostError, match="no longer open"):
        vm.complete(a.ticket, True)
    with pytest.raises(rpl.HostError, match="no async call has ticket 999"):
        vm.complete(999, True)
    with pytest.raises(TypeError, match="returns a bool"):
        vm2, _ = api_vm()
        start(vm2)
        vm2.emit("Walk")
        (c,) = vm2.tick().calls
        vm2.complete(c.ticket)


def test_calls_at_the_wrong_time_are_refused():
    vm, _ = api_vm()
    vm.set("speed", 1.0)
    with pytest.raises(rpl.HostError, match="staged"):
        vm.advance_to(100)
    vm.tick()
    assert vm.next_due_tick() >= vm.tick_number
    with pytest.raises(KeyError, match="no global"):
        vm.global_("nope")
    with pytest.raises(KeyError):
        vm.state("Nobody")
    with pytest.raises(KeyError):
        vm.state("Walker#7")
    with pytest.raises(rpl.HostError, match="record=True"):
        vm.recording()


def test_a_host_function_may_not_reenter_its_vm():
    holder = {}

    def add(a, b):
        holder["vm"].tick()
        return 0

    vm, _ = api_vm(externs={"add": add})
    holder["vm"] = vm
    start(vm)
    vm.emit("Go", 1, {"x": 0.0, "y": 0.0})
    r = vm.tick()
    (fault,) = [x for x in r.records if x["kind"] == "fault"]
    assert "Already borrowed" in fault["message"] or "already" in fault["message"].lower()


# Scenarios, records and the CLI.

def rpl_bin():
    b = os.environ.get("RPL_BIN")
    if not b:
        pytest.skip("RPL_BIN is not set (cargo test runs these with it)")
    return b


def test_a_scenario_run_gives_the_clis_trace(tmp_path):
    p = rpl.compile_file(ROOT / "examples" / "patrol.rpl")
    run = rpl.run_file(p, ROOT / "examples" / "patrol.toml")
    assert run.ticks > 0 and len(run.records) > 100
    trace = tmp_path / "patrol.jsonl"
    subprocess.run([rpl_bin(), "run", "examples/patrol.rpl", "--quiet", "--trace", str(trace)],
                   cwd=ROOT, capture_output=True, text=True, check=True)
    cli = [json.loads(l) for l in trace.read_text().splitlines()]
    cli = [r for r in cli if r.get("kind") not in ("header", "sensor")]
    assert run.records == cli


def test_a_recording_replays_here_and_in_the_cli(tmp_path):
    p = rpl.compile_file(ROOT / "examples" / "patrol.rpl")
    run = rpl.run_file(p, ROOT / "examples" / "patrol.toml", record=True)
    assert rpl.replay(p, run.recording) == (run.ticks, len(run.records))
    f = tmp_path / "patrol.rplrec"
    f.write_text(run.recording)
    subprocess.run([rpl_bin(), "replay", str(f), "--program", "examples/patrol.rpl"],
                   cwd=ROOT, capture_output=True, text=True, check=True)


def test_a_stepped_vm_records_and_a_tampered_record_diverges():
    vm, _ = api_vm(record=True)
    start(vm)
    vm.emit("Go", 2, {"x": 1.0, "y": 1.0})
    vm.emit("Walk")
    (c,) = vm.tick().calls
    vm.tick()
    vm.complete(c.ticket, False)
    vm.tick()
    text = vm.recording()
    p = rpl.compile(API, "api.rpl")
    ticks, records = rpl.replay(p, text)
    assert ticks == 3 and records > 5
    # What `add` returned is in the record; change it and the trace differs.
    lines = text.splitlines()
    bad = "\n".join(l.replace('"i":2', '"i":3') if '"sync"' in l else l for l in lines) + "\n"
    assert bad != text
    with pytest.raises(rpl.ReplayDiverged) as e:
        rpl.replay(p, bad)
    assert e.value.tick == 0 and e.value.recorded != e.value.replayed
    with pytest.raises(ValueError, match="not a record"):
        rpl.replay(p, "hello\n")


def test_a_bad_scenario_names_its_line():
    p = rpl.compile(API, "api.rpl")
    with pytest.raises(rpl.ScenarioError, match="s.toml"):
        rpl.run(p, "[run]\nperiod = \"fast\"\n", name="s.toml")
