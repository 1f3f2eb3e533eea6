#!/usr/bin/env python3
"""Plants each of the mutants the test audit of issue 9 found surviving, runs
the test that is meant to kill it, and checks that the test fails. Restores
the file after each one. Run from the repository root, on a clean tree:

    python3 scripts/planted_mutants.py            # all of them
    python3 scripts/planted_mutants.py 3 7        # some, by number

The mutants are the table `scripts/mutants.toml`. Exit status 0 when every
planted mutant was killed. TESTING.md lists them with the test that kills
each.
"""

import subprocess
import sys
import time
import tomllib
from pathlib import Path

# (what, file, original text, mutated text, test command), from the table.
with open(Path(__file__).with_name("mutants.toml"), "rb") as f:
    MUTANTS = [(m["what"], m["file"], m["from"], m["to"], m["test"])
               for m in tomllib.load(f)["mutant"]]


def main():
    picks = [int(a) for a in sys.argv[1:]] or range(1, len(MUTANTS) + 1)
    survivors = []
    # Each test must pass on the clean tree first, or its failure on a
    # mutant says nothing.
    clean = {}
    for n in picks:
        test = MUTANTS[n - 1][4]
        if tuple(test) not in clean:
            clean[tuple(test)] = subprocess.run(test, capture_output=True, text=True).returncode == 0
        if not clean[tuple(test)]:
            print(f"{n:2} {MUTANTS[n - 1][0]}: its test fails on the clean tree")
            survivors.append(n)
    for n in picks:
        if n in survivors:
            continue
        what, path, old, new, test = MUTANTS[n - 1]
        with open(path) as f:
            text = f.read()
        if text.count(old) != 1:
            print(f"{n:2} {what}: the original text is not in {path} exactly once")
            survivors.append(n)
            continue
        start = time.time()
        try:
            with open(path, "w") as f:
                f.write(text.replace(old, new))
            r = subprocess.run(test, capture_output=True, text=True)
        finally:
            with open(path, "w") as f:
                f.write(text)
        built = "error[" not in r.stderr
        killed = r.returncode != 0 and built
        verdict = "killed" if killed else ("DOES NOT BUILD" if not built else "SURVIVED")
        print(f"{n:2} {what}: {verdict} by `{' '.join(test[2:])}` ({time.time() - start:.0f} s)",
              flush=True)
        if not killed:
            survivors.append(n)
    if survivors:
        print(f"not killed: {survivors}")
        sys.exit(1)
    print(f"all {len(list(picks))} killed")


if __name__ == "__main__":
    main()
