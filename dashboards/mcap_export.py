"""``bench export RUN.rrd --mcap OUT.mcap``: a recording as MCAP, the container ROS 2 and Foxglove read.

Messages are JSON with a JSON Schema per channel (``foxglove.Log`` for the events, where Foxglove has a schema that
fits; the others ours).  Log time is the world's tick x the tick's period, so episodes follow one another on one
timeline, as in the Rerun recording.  Channels:

    /vehicles   every entity of the tick: x, y [m], vx [m/s], lane, active, crashed (the recording's state)
    /commands   the tick's command per CAV: kind (0 accel, 1 meta-action, 2 brake, 3 fallback), action, accel
    /modes      the coordinator's FSM mode (S1 | S2), at each switch
    /events     the coordinator's event log (foxglove.Log)
    /metrics    each episode's metrics, at its last tick
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from dashboards.rrd_read import RecordedRun, load_run

NUMBERS = {"type": "array", "items": {"type": "number"}}
INTEGERS = {"type": "array", "items": {"type": "integer"}}
BOOLS = {"type": "array", "items": {"type": "boolean"}}
SCHEMAS = {
    "/vehicles": ("tricod.Vehicles", {"type": "object", "properties": {
        "tick": {"type": "integer"}, "episode": {"type": "integer"}, "step": {"type": "integer"},
        "time": {"type": "number", "description": "simulation time in the episode [s]"},
        "x": NUMBERS, "y": NUMBERS, "vx": NUMBERS, "lane": INTEGERS, "active": BOOLS, "crashed": BOOLS},
        "required": ["tick", "x", "y"]}),
    "/commands": ("tricod.Command", {"type": "object", "properties": {
        "tick": {"type": "integer"}, "kind": INTEGERS, "action": INTEGERS, "accel": NUMBERS,
        "how": {"type": "string", "description": "real time: fresh | held | fallback"},
        "plan_offset": {"type": "integer"}}, "required": ["tick", "kind", "action", "accel"]}),
    "/modes": ("tricod.Mode", {"type": "object", "properties": {
        "tick": {"type": "integer"}, "mode": {"enum": ["S1", "S2"]}}, "required": ["tick", "mode"]}),
    "/events": ("foxglove.Log", {"type": "object", "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
        "line": {"type": "integer"}}, "required": ["timestamp", "level", "message", "name"]}),
    "/metrics": ("tricod.EpisodeMetrics", {"type": "object", "properties": {
        "tick": {"type": "integer"}, "episode": {"type": "integer"}, "metrics": {"type": "object"}},
        "required": ["tick", "metrics"]}),
}
_MODE = re.compile(r"mode_switch .*'mode': '(S[12])'")


def _period(run: RecordedRun) -> float:
    """The tick's period [s], from the states' simulation time and episode step."""
    ratios = [float(r["time"][0]) / float(r["ep_step"][0]) for r in run.rows.values()
              if "time" in r and "ep_step" in r and float(r["ep_step"][0]) > 0]
    return float(np.median(ratios)) if ratios else 1.0 / 15


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def messages(run: RecordedRun) -> list[tuple[str, int, dict]]:
    """(channel, tick, message) of the recording, in tick order."""
    out = []
    for tick in sorted(run.rows):
        r = run.rows[tick]
        msg = {"tick": int(tick)} | {k: _plain(r[k]) for k in ("x", "y", "vx") if k in r}
        msg |= {k: np.asarray(r[k]).astype(int).tolist() for k in ("lane",) if k in r}
        msg |= {k: np.asarray(r[k]).astype(bool).tolist() for k in ("active", "crashed") if k in r}
        for k in ("episode", "ep_step", "time"):
            if k in r and r[k] is not None:
                msg["step" if k == "ep_step" else k] = _plain(r[k])[0]
        out.append(("/vehicles", tick, msg))
    for tick in sorted(run.commands):
        c = run.commands[tick]
        out.append(("/commands", tick, {"tick": int(tick), **{k: _plain(v) for k, v in c.items()},
                                        **run.executed.get(tick, {})}))
    for tick, text in run.events:
        m = _MODE.match(text)
        if m:
            out.append(("/modes", tick, {"tick": int(tick), "mode": m.group(1)}))
        out.append(("/events", tick, {"level": 2, "message": text, "name": "coordinator", "file": "", "line": 0}))
    ends = sorted({int(t) for t in run.rows if run.rows[t].get("ep_step") is not None})
    starts = sorted(run.episodes)
    for i, m in enumerate(run.live_metrics):
        nxt = starts[i + 1] if i + 1 < len(starts) else None
        last = max((t for t in ends if nxt is None or t < nxt), default=0)
        out.append(("/metrics", last, {"tick": last, "episode": i, "metrics": {k: _plain(v) for k, v in m.items()}}))
    return sorted(out, key=lambda m: m[1])


def export_mcap(rrd: str | Path | list, out: str | Path) -> dict:
    """Write the recording ``rrd`` (a file or its parts) as MCAP; returns {channel: messages written}."""
    from mcap.writer import Writer  # lazy: only the export needs it

    run = load_run(rrd)
    dt = _period(run)
    counts = {ch: 0 for ch in SCHEMAS}
    with open(out, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="tricod-bench")
        chans = {}
        for topic, (name, schema) in SCHEMAS.items():
            sid = w.register_schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())
            chans[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        for topic, tick, msg in messages(run):
            ns = int(round(tick * dt * 1e9))
            if topic == "/events":
                msg = {"timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9}} | msg
            w.add_message(channel_id=chans[topic], log_time=ns, publish_time=ns, data=json.dumps(msg).encode())
            counts[topic] += 1
        w.finish()
    return counts
