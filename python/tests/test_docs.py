"""docs/python.md's five-minute example runs as written."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_five_minute_example_runs():
    text = (ROOT / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks and "rpl.Vm(" in blocks[0]
    exec(compile(blocks[0], "docs/python.md", "exec"), {})
