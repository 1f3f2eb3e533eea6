"""A Python host function called from RPL, against a plain Python call
(BENCHMARKS.md, "Python"). Build the wheel with `--release` first:

    maturin build --release -m python/Cargo.toml -o target/wheels
    pip install --force-reinstall --no-deps target/wheels/rpl-*.whl
    python3 python/bench/host_call.py

Each row is the best of 7 runs of N calls, per call. The RPL rows run one
behaviour that makes N calls in one tick; "loop only" is the same loop
calling nothing, so that "RPL → Python, the call" is the call alone.
"""

import time

import rpl

N = 100_000

SRC = """
extern fn f(x: int) -> int;
var total: int = 0;
@Go (n: int, call: bool);
$Calls(n: int, call: bool) {
    let i = 0;
    while i < n {
        if call { total = f(total); } else { total = total + 1; }
        i += 1;
    }
}
#@Go(n, call) { join $Calls(n, call); }
"""


def f(x):
    return x + 1


def rpl_run(call):
    program = rpl.compile(SRC, "host_call.rpl")
    vm = rpl.Vm(program, {"f": f}, limits={"slice": 100_000_000, "budget": 100_000_000}, trace="essential")
    vm.emit("Go", N, call)
    t = time.perf_counter()
    vm.tick()
    dt = time.perf_counter() - t
    assert vm.global_("total") == N and vm.state("Calls") == "finished"
    return dt


def python_run():
    x = 0
    t = time.perf_counter()
    for _ in range(N):
        x = f(x)
    dt = time.perf_counter() - t
    assert x == N
    return dt


def best(fn, *a):
    return min(fn(*a) for _ in range(7))


def main():
    calls = best(rpl_run, True)
    loop = best(rpl_run, False)
    py = best(python_run)
    ns = lambda s: s / N * 1e9
    print(f"RPL → Python, loop and call: {ns(calls):.0f} ns a call")
    print(f"RPL loop only:               {ns(loop):.0f} ns an iteration")
    print(f"RPL → Python, the call:      {ns(calls - loop):.0f} ns")
    print(f"Python → Python (a for loop): {ns(py):.0f} ns a call")
    print(f"ratio, the call against Python's loop and call: {(calls - loop) / py:.2f}×")


if __name__ == "__main__":
    main()
