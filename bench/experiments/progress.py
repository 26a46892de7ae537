"""Progress files of long experiments: one JSON object a line, appended as each unit of work finishes.

A fault campaign (``cases.jsonl``) and a real-time campaign (``rows.jsonl``) resume from theirs.  A run killed
while it wrote leaves a torn last line: ``read_rows`` drops it (that unit runs again) and says so on stderr; a bad
line anywhere else is damage, not an interruption, and is an error naming the file and the line.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def read_rows(path: Path) -> list[dict]:
    """The rows of ``path`` (none if it does not exist), less a torn last line."""
    if not path.exists():
        return []
    lines = path.read_text().split("\n")
    rows = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            if n == len(lines):  # no newline after it: the write was cut off
                print(f"{path}: line {n} is incomplete (a run stopped while writing it): it runs again",
                      file=sys.stderr)
                break
            raise ValueError(f"{path}: line {n} is not JSON ({e.msg}); remove it to run that unit again") from e
        if not isinstance(row, dict):
            raise ValueError(f"{path}: line {n} is {type(row).__name__}, not an object")
        rows.append(row)
    return rows


def append_row(path: Path, row: dict) -> None:
    """Append ``row`` as one line, written in one call and flushed; a torn last line before it is cut off first
    (``read_rows`` dropped it: its unit is being run again)."""
    if path.exists() and path.stat().st_size:
        data = path.read_bytes()
        if not data.endswith(b"\n"):
            with path.open("r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)
    with path.open("a") as f:
        f.write(json.dumps(row, default=float) + "\n")
        f.flush()
