"""Interface files from rosbags' ROS 2 Jazzy type store, for the bridge's
tests: nothing of ROS's own files is shipped in the repository.

Usage: interfaces.py OUT
Writes each message type of the store as OUT/<pkg>/msg/<Name>.msg (a
`share` folder, as AMENT_PREFIX_PATH's prefixes hold), and prints one JSON
object {type name: RIHS01 hash as rosbags computes it}."""

import json
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

TS = get_typestore(Stores.ROS2_JAZZY)


def render(desc):
    kind, rest = desc
    if kind == Nodetype.BASE:
        name, bound = rest
        return f"{name}<={bound}" if bound else name
    if kind == Nodetype.NAME:
        pkg, _, leaf = rest.split("/")
        return f"{pkg}/{leaf}"
    sub, n = rest
    if kind == Nodetype.ARRAY:
        return f"{render(sub)}[{n}]"
    return f"{render(sub)}[<={n}]" if n else f"{render(sub)}[]"


def literal(ctype, value):
    if ctype == "string":
        return json.dumps(value)
    if ctype == "bool":
        return "true" if value else "false"
    return repr(value)


def main():
    out = Path(sys.argv[1])
    hashes = {}
    for name, (consts, fields) in TS.fielddefs.items():
        pkg, kind, leaf = name.split("/")
        lines = [f"{ctype} {cname}={literal(ctype, value)}" for cname, ctype, value in consts]
        lines += [f"{render(desc)} {fname}" for fname, desc in fields]
        path = out / pkg / kind / f"{leaf}.msg"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(lines) + "\n")
        hashes[name] = TS.hash_rihs01(name)
    print(json.dumps(hashes))


if __name__ == "__main__":
    main()
