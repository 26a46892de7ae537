"""The wire codec of schema 1 before msgspec (frozen dataclasses, ``json`` and a hand-written validator),
kept unchanged as the baseline of ``bench perf protocol`` only: nothing else imports it.

Messages as frozen dataclasses, encoded as ``{"v": 1, "type": <class name>, ...fields}`` with ``json``;
``decode`` validated them field by field.  Limits, reasons and ``DecodeError`` are the schema's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any

from bench.runtime.protocol import (
    ACCEL_LIMIT,
    MAX_CAVS,
    MAX_ENTITIES,
    MODES,
    SCHEMA_VERSION,
    DecodeError,
)
from world.actions import COMMAND_KINDS, SHIELD_ACTIONS
from world.scene_columns import FIELDS_B, FIELDS_F, FIELDS_I


# ------------------------------------------------------------------ messages
@dataclass(frozen=True)
class WorldState:
    """The scene at the start of step ``step``: twin-world arrays of every entity."""

    episode: int
    step: int
    time: float  # simulation time [s]
    n_cavs: int
    lanes: int
    speed_limit: float  # [m/s]
    dt: float  # [s]
    scene: dict  # column -> list (world.twin FIELDS_*)
    done: bool = False
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class LocalObs:
    """CAV ``vid``'s local observation (K rows x 6 features, world.observation)."""

    episode: int
    step: int
    vid: int
    obs: list  # K x 6
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class Proposal:
    """An agent's proposal: ranked action probabilities (paper order) or an acceleration."""

    episode: int
    step: int
    vid: int
    kind: str = "probs"  # probs | accel
    probs: list = field(default_factory=list)  # 5 probabilities
    accel: float = 0.0  # [m/s^2]
    policy: str = ""
    compute_ms: float = 0.0
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class Command:
    """The joint command for step ``step``: one {kind, action, accel} per CAV."""

    episode: int
    step: int
    actions: list
    mode: str = "S2"
    replaced: list = field(default_factory=list)  # [{cav, old, new, old_margin, new_margin}]
    stand_ins: list = field(default_factory=list)  # CAVs whose proposal was missing
    decision_ms: float = 0.0
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class Event:
    """Something worth a line in the log: mode switch, replaced action, fallback, agent lost/joined..."""

    episode: int
    step: int
    event: str  # mode_switch | replaced_action | fallback | agent_lost | agent_joined | ...
    source: str = ""
    cav: int = -1
    detail: dict = field(default_factory=dict)
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class EpisodeSummary:
    episode: int
    metrics: dict
    counters: dict = field(default_factory=dict)
    seq: int = 0
    t_send: float = 0.0


@dataclass(frozen=True)
class StreamEnd:
    """A publisher's last sequence number per key, sent when it closes (loss at the end of a stream)."""

    source: str
    last_seq: dict  # full key -> last sequence number
    episode_starts: dict = field(default_factory=dict)  # full key -> [[episode, first sequence number], ...]
    seq: int = 0
    t_send: float = 0.0


MESSAGE_TYPES = {c.__name__: c for c in (WorldState, LocalObs, Proposal, Command, Event, EpisodeSummary,
                                          StreamEnd)}
_FIELDS = {c: dataclasses.fields(c) for c in MESSAGE_TYPES.values()}


# ------------------------------------------------------------------ encoding
def stamp(msg, seq: int):
    """A copy of ``msg`` with sequence number and send time set."""
    return dataclasses.replace(msg, seq=seq, t_send=time.time())


def encode(msg) -> bytes:
    # a shallow dict: fields hold plain JSON data, and ``dataclasses.asdict``'s deep copy of a scene's
    # columns took three times as long as the JSON encoding itself (same bytes)
    d = {"v": SCHEMA_VERSION, "type": type(msg).__name__}
    d.update({f.name: getattr(msg, f.name) for f in _FIELDS[type(msg)]})
    return json.dumps(d, separators=(",", ":"), allow_nan=False).encode()


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _field(d, name):
    if name not in d:  # nested entries (a command's actions) are not filled with defaults
        raise DecodeError("invalid-field", f"{name} missing")
    return d[name]


def _check_int(d, name, lo, hi):
    v = _field(d, name)
    if isinstance(v, bool) or not isinstance(v, int):
        raise DecodeError("invalid-field", f"{name} must be an integer, got {v!r}")
    if not lo <= v <= hi:
        raise DecodeError("out-of-range", f"{name}={v} not in [{lo}, {hi}]")


def _check_num(d, name, lo=-math.inf, hi=math.inf):
    v = _field(d, name)
    if not _finite(v):
        raise DecodeError("invalid-field", f"{name} must be a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise DecodeError("out-of-range", f"{name}={v} not in [{lo}, {hi}]")


def _check_common(d):
    _check_int(d, "seq", 0, 2**62)
    _check_num(d, "t_send", 0.0)
    if "episode" in d:
        _check_int(d, "episode", 0, 10**9)
    if "step" in d:
        _check_int(d, "step", 0, 10**9)


def _validate_world_state(d):
    _check_num(d, "time", 0.0)
    _check_int(d, "n_cavs", 1, MAX_CAVS)
    _check_int(d, "lanes", 1, 10)
    _check_num(d, "speed_limit", 0.0, 100.0)
    _check_num(d, "dt", 1e-4, 10.0)
    if not isinstance(d["done"], bool):
        raise DecodeError("invalid-field", f"done must be a boolean, got {d['done']!r}")
    scene = d["scene"]
    if not isinstance(scene, dict):
        raise DecodeError("invalid-field", "scene must be an object")

    n = None
    for name in FIELDS_F + FIELDS_I + FIELDS_B:
        col = scene.get(name)
        if not isinstance(col, list):
            raise DecodeError("invalid-field", f"scene.{name} missing or not a list")
        if n is None:
            n = len(col)
            if not 1 <= n <= MAX_ENTITIES:
                raise DecodeError("out-of-range", f"scene has {n} entities, not in [1, {MAX_ENTITIES}]")
        elif len(col) != n:
            raise DecodeError("invalid-field", f"scene.{name} has {len(col)} entries, expected {n}")
        if name in FIELDS_B:
            ok = all(isinstance(v, bool) for v in col)
        elif name in FIELDS_I:
            ok = all(isinstance(v, int) and not isinstance(v, bool) for v in col)
        else:
            ok = all(_finite(v) for v in col)
        if not ok:
            raise DecodeError("invalid-field", f"scene.{name} holds a value of the wrong type or not finite")
    ci = scene["cav_index"]
    if sorted(c for c in ci if c >= 0) != list(range(d["n_cavs"])):
        raise DecodeError("out-of-range", f"scene.cav_index does not hold CAVs 0..{d['n_cavs'] - 1}")


def _validate_local_obs(d):
    _check_int(d, "vid", 0, MAX_CAVS - 1)
    obs = d["obs"]
    if not isinstance(obs, list) or not obs or not all(isinstance(r, list) and len(r) == 6 for r in obs):
        raise DecodeError("invalid-field", "obs must be a non-empty list of rows of 6 numbers")
    for r in obs:
        for v in r:
            if not _finite(v):
                raise DecodeError("invalid-field", f"obs holds {v!r}")
            if not -1.0 <= v <= 1.0:
                raise DecodeError("out-of-range", f"obs value {v} not in [-1, 1]")


def _validate_proposal(d):
    _check_int(d, "vid", 0, MAX_CAVS - 1)
    if d["kind"] not in ("probs", "accel"):
        raise DecodeError("invalid-field", f"kind must be probs or accel, got {d['kind']!r}")
    if d["kind"] == "probs":
        p = d["probs"]
        if not isinstance(p, list) or len(p) != 5 or not all(_finite(v) for v in p):
            raise DecodeError("invalid-field", f"probs must be 5 finite numbers, got {p!r}")
        if any(v < 0 or v > 1 for v in p) or abs(sum(p) - 1.0) > 1e-3:
            raise DecodeError("out-of-range", f"probs {p!r} are not a probability vector")
    _check_num(d, "accel", -ACCEL_LIMIT, ACCEL_LIMIT)
    _check_num(d, "compute_ms", 0.0)
    if not isinstance(d["policy"], str):
        raise DecodeError("invalid-field", "policy must be a string")


def _validate_command(d):
    acts = d["actions"]
    if not isinstance(acts, list) or not 1 <= len(acts) <= MAX_CAVS:
        raise DecodeError("invalid-field", "actions must be a list of 1..10 entries")
    for a in acts:
        if not isinstance(a, dict) or a.get("kind") not in COMMAND_KINDS:
            raise DecodeError("invalid-field", f"command entry {a!r} has no valid kind")
        _check_int(a, "action", 0, SHIELD_ACTIONS - 1)  # BRAKE with kind brake
        _check_num(a, "accel", -ACCEL_LIMIT, ACCEL_LIMIT)
    if d["mode"] not in MODES:
        raise DecodeError("invalid-field", f"mode must be one of {MODES}, got {d['mode']!r}")
    _check_num(d, "decision_ms", 0.0)


def _validate_event(d):
    if not isinstance(d["event"], str) or not d["event"]:
        raise DecodeError("invalid-field", "event must be a non-empty string")
    _check_int(d, "cav", -1, MAX_CAVS - 1)
    if not isinstance(d["detail"], dict):
        raise DecodeError("invalid-field", "detail must be an object")


def _validate_summary(d):
    if not isinstance(d["metrics"], dict) or not isinstance(d["counters"], dict):
        raise DecodeError("invalid-field", "metrics and counters must be objects")


def _validate_stream_end(d):
    if not isinstance(d["source"], str) or not isinstance(d["last_seq"], dict):
        raise DecodeError("invalid-field", "source must be a string and last_seq an object")
    for k, v in d["last_seq"].items():
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise DecodeError("out-of-range", f"last_seq[{k!r}] = {v!r}")
    if not isinstance(d["episode_starts"], dict):
        raise DecodeError("invalid-field", "episode_starts must be an object")
    for k, v in d["episode_starts"].items():
        ok = isinstance(v, list) and all(isinstance(p, list) and len(p) == 2 and all(
            isinstance(x, int) and not isinstance(x, bool) for x in p) for p in v)
        if not ok:
            raise DecodeError("invalid-field", f"episode_starts[{k!r}] must be a list of [episode, seq] pairs")


VALIDATORS = {"StreamEnd": _validate_stream_end, "WorldState": _validate_world_state, "LocalObs": _validate_local_obs, "Proposal": _validate_proposal,
              "Command": _validate_command, "Event": _validate_event, "EpisodeSummary": _validate_summary}


def decode(payload: bytes, expect: type | tuple | None = None):
    """Validate and decode one message; raises ``DecodeError`` naming the reason and field."""
    try:
        d = json.loads(payload)
    except (UnicodeDecodeError, ValueError) as exc:
        raise DecodeError("malformed", f"not JSON ({exc.__class__.__name__})") from None
    if not isinstance(d, dict):
        raise DecodeError("malformed", "not a JSON object")
    if d.get("v") != SCHEMA_VERSION:
        raise DecodeError("version", f"schema version {d.get('v')!r}, expected {SCHEMA_VERSION}")
    cls = MESSAGE_TYPES.get(d.get("type"))
    if cls is None:
        raise DecodeError("unknown-type", f"type {d.get('type')!r}")
    if expect is not None:
        allowed = expect if isinstance(expect, tuple) else (expect,)
        if cls not in allowed:
            raise DecodeError("unexpected-type", f"{cls.__name__} where {[c.__name__ for c in allowed]} expected")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    body = {k: v for k, v in d.items() if k not in ("v", "type")}
    unknown = [k for k in body if k not in fields]
    if unknown:
        raise DecodeError("invalid-field", f"unknown field {unknown[0]!r} in {cls.__name__}")
    for name, f in fields.items():
        if name not in body:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise DecodeError("invalid-field", f"{cls.__name__}.{name} missing")
            body[name] = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    _check_common(body)
    VALIDATORS[cls.__name__](body)
    return cls(**body)
