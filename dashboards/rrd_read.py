"""Read a run back from ``.rrd`` files with rerun 0.41's chunk API (no datafusion needed).

``load_run(paths)`` returns the world states per step (the columns ``bench`` logged to
``world/state``), the static metadata, and the coordinator's event log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rerun.chunk import LazyChunkStream, RrdReader

STATE_COLUMNS = ("x", "y", "vx", "lane", "crashed", "active", "time", "episode", "ep_step")


@dataclass
class RecordedRun:
    steps: np.ndarray  # global ticks with a world state, sorted
    state: dict[str, np.ndarray]  # column -> (T, M) (or (T,) for time, episode, ep_step)
    meta: dict[str, np.ndarray]
    events: list[tuple[int, str]] = field(default_factory=list)  # (tick, text)
    entities: set[str] = field(default_factory=set)

    def episode(self, ep: int) -> dict[str, np.ndarray]:
        sel = self.state["episode"] == ep
        return {k: v[sel] for k, v in self.state.items()}


def _chunks(paths):
    streams = [RrdReader(str(p)).stream() for p in paths]
    return LazyChunkStream.merge(*streams).collect().stream()


def _col(rb, name):
    for i, n in enumerate(rb.schema.names):
        if n == name or n.endswith(":" + name):
            return rb.column(i).to_pylist()
    return None


def load_run(paths: list[str | Path] | str | Path) -> RecordedRun:
    if isinstance(paths, (str, Path)):
        paths = [paths]
    for p in paths:
        if not Path(p).is_file():
            raise FileNotFoundError(f"recording {p}: no such file")
    rows: dict[int, dict] = {}
    meta: dict[str, np.ndarray] = {}
    events: list[tuple[int, str]] = []
    entities: set[str] = set()
    for c in _chunks(paths):
        path = c.entity_path
        entities.add(path)
        rb = c.to_record_batch()
        if path == "/world/state":
            steps = _col(rb, "step")
            cols = {k: _col(rb, k) for k in STATE_COLUMNS}
            for i, s in enumerate(steps):
                rows[int(s)] = {k: (np.asarray(v[i]) if v is not None and v[i] is not None else None)
                                for k, v in cols.items()}
        elif path == "/world/meta":
            for k in ("role", "length", "cav_cols", "hazard"):
                v = _col(rb, k)
                if v:
                    meta[k] = np.asarray(v[-1])
        elif path == "/coord/events":
            steps, texts = _col(rb, "step"), _col(rb, "text")
            for s, t in zip(steps, texts):
                events.append((int(s), t[0] if isinstance(t, list) else t))
    ticks = np.array(sorted(rows), dtype=np.int64)
    state = {}
    for k in STATE_COLUMNS:
        vals = [rows[t][k] for t in ticks]
        if vals and all(v is not None for v in vals):
            arr = np.array(vals)
            state[k] = arr.reshape(len(ticks), -1) if k not in ("time", "episode", "ep_step") else arr.reshape(-1)
    events.sort()
    return RecordedRun(steps=ticks, state=state, meta=meta, events=events, entities=entities)
