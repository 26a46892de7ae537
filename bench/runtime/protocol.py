"""Every wire message of the bench, its key expression, and validating encode/decode.

One schema: each message is a frozen ``msgspec.Struct`` whose annotations (types, ``Meta`` ranges,
``Literal`` choices) are the validation; the few rules across fields (a probability vector sums to
1, a scene's columns are equally long) are the structs' ``__post_init__``.  Messages travel as UTF-8
JSON objects ``{"type": <class name>, ...fields, "v": SCHEMA_VERSION}`` (a tagged union on ``type``;
no pickle; JSON round-trips floats exactly, which the lockstep determinism relies on).  ``decode``
rejects, with a ``DecodeError`` whose ``reason`` is one of ``REASONS`` and whose text names the
field (``$.scene.speed[0]``) and value: bytes that are not a JSON object, another schema version, an
unknown or unexpected type, a missing/ill-typed/unknown field, an out-of-range value.

Key expressions (``key``), all under ``tricod/<run_id>``::

    world/state            WorldState      world -> coordinator, recorder
    world/obs/<vid>        LocalObs        world -> agent <vid>
    agent/<vid>/proposal   Proposal        agent -> coordinator
    coord/command          Command         coordinator -> world
    events                 Event           anyone -> recorder, launcher
    world/summary          EpisodeSummary  world -> launcher
    streams/<role>/<id>    StreamEnd       anyone -> anyone (last sequence numbers at close)
    alive/<role>/<id>      liveliness tokens

Units: times [s] (``t_send`` is Unix time), distances [m], speeds [m/s], accelerations [m/s^2].
"""

from __future__ import annotations

import math
import time
from typing import Annotated, Literal, TypedDict, Union

import msgspec
from msgspec import Meta

from world.actions import COMMAND_KINDS, SHIELD_ACTIONS
from world.dimensions import DEFAULT_FREQUENCY
from agents.tricod.scene_columns import FIELDS_B, FIELDS_F, FIELDS_I

SCHEMA_VERSION = 1
MAX_CAVS = 10
MAX_ENTITIES = 2000
REASONS = ("malformed", "version", "unknown-type", "unexpected-type", "invalid-field", "out-of-range")
MODES = ("S1", "S2")
ACCEL_LIMIT = 20.0  # [m/s^2] largest acceleration a message may carry


class DecodeError(ValueError):
    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def key(run_id: str, *parts: str) -> str:
    return "/".join(("tricod", run_id) + tuple(str(p) for p in parts))


# ------------------------------------------------------------------ field types
Count = Annotated[int, Meta(ge=0, le=10**9)]
Seq = Annotated[int, Meta(ge=0, le=2**62)]
NonNeg = Annotated[float, Meta(ge=0.0)]
Accel = Annotated[float, Meta(ge=-ACCEL_LIMIT, le=ACCEL_LIMIT)]
Vid = Annotated[int, Meta(ge=0, le=MAX_CAVS - 1)]
Unit = Annotated[float, Meta(ge=-1.0, le=1.0)]

Scene = TypedDict("Scene", {**{n: list[float] for n in FIELDS_F}, **{n: list[int] for n in FIELDS_I},
                            **{n: list[bool] for n in FIELDS_B}})  # column -> one entry per entity


class Replacement(TypedDict):
    """An action the projection replaced: CAV ``cav``'s proposed ``old`` by ``new`` (their shield margins [m], -1: a
    collision in the horizon)."""

    cav: Vid
    old: Annotated[int, Meta(ge=0, le=SHIELD_ACTIONS - 1)]
    new: Annotated[int, Meta(ge=0, le=SHIELD_ACTIONS - 1)]
    old_margin: float
    new_margin: float


class CommandEntry(TypedDict):
    kind: Literal[COMMAND_KINDS]
    action: Annotated[int, Meta(ge=0, le=SHIELD_ACTIONS - 1)]  # BRAKE with kind brake
    accel: Accel


def _bad(reason: str, detail: str):
    """A rule across fields failed (raised in ``__post_init__``; msgspec turns it into its error)."""
    return ValueError(f"{reason}: {detail}")


class _Message(msgspec.Struct, frozen=True, kw_only=True, tag_field="type", tag=True, forbid_unknown_fields=True):
    v: Literal[SCHEMA_VERSION] = SCHEMA_VERSION
    seq: Seq = 0
    t_send: NonNeg = 0.0


# ------------------------------------------------------------------ messages
class WorldState(_Message, frozen=True):
    """The scene at the start of step ``step``: twin-world arrays of every entity."""

    episode: Count
    step: Count
    time: NonNeg  # simulation time [s]
    n_cavs: Annotated[int, Meta(ge=1, le=MAX_CAVS)]
    lanes: Annotated[int, Meta(ge=1, le=10)]
    speed_limit: Annotated[float, Meta(ge=0.0, le=100.0)]  # [m/s]
    dt: Annotated[float, Meta(ge=1e-4, le=10.0)]  # [s]
    scene: Scene
    done: bool = False
    tick: Count = 0  # the world's tick across episodes: every process's Rerun "step" timeline
    command_lag: Count = 0  # [ticks] how much older than the tick it was applied at the last command's state was
    # (0: on time; real time under delay: the coordinator grows the shield's response times by it)

    def __post_init__(self):
        n = len(self.scene["x"])
        if not 1 <= n <= MAX_ENTITIES:
            raise _bad("out-of-range", f"scene has {n} entities, not in [1, {MAX_ENTITIES}]")
        for name in FIELDS_F + FIELDS_I + FIELDS_B:
            col = self.scene[name]
            if len(col) != n:
                raise _bad("invalid-field", f"scene.{name} has {len(col)} entries, expected {n}")
            if name in FIELDS_F and not math.isfinite(sum(col)):  # a sum of finite values is finite
                raise _bad("invalid-field", f"scene.{name} holds a value that is not finite")
        if sorted(c for c in self.scene["cav_index"] if c >= 0) != list(range(self.n_cavs)):
            raise _bad("out-of-range", f"scene.cav_index does not hold CAVs 0..{self.n_cavs - 1}")


class LocalObs(_Message, frozen=True):
    """CAV ``vid``'s local observation (K rows x 6 features, world.observation)."""

    episode: Count
    step: Count
    vid: Vid
    obs: Annotated[list[Annotated[list[Unit], Meta(min_length=6, max_length=6)]], Meta(min_length=1)]  # K x 6
    tick: Count = 0  # as WorldState.tick
    dt: Annotated[float, Meta(ge=1e-4, le=10.0)] = 1.0 / DEFAULT_FREQUENCY  # [s] the world's control period (the LQR's)


class Proposal(_Message, frozen=True):
    """An agent's proposal: ranked action probabilities (paper order) or an acceleration."""

    episode: Count
    step: Count
    vid: Vid
    kind: Literal["probs", "accel"] = "probs"
    probs: list[Annotated[float, Meta(ge=0.0, le=1.0)]] = []  # 5 probabilities
    accel: Accel = 0.0  # [m/s^2]
    policy: str = ""
    compute_ms: NonNeg = 0.0
    error: str = ""  # the policy's failure this tick (a plug-in that raised or returned no probabilities): the
    # probabilities are the stand-in's (agents.plugins.Guarded)

    def __post_init__(self):
        if self.kind == "probs":
            if len(self.probs) != 5:
                raise _bad("invalid-field", f"probs must be 5 numbers, got {self.probs!r}")
            if abs(sum(self.probs) - 1.0) > 1e-3:
                raise _bad("out-of-range", f"probs {self.probs!r} are not a probability vector")


class Command(_Message, frozen=True):
    """The joint command computed from the state of step ``step``: one {kind, action, accel} per CAV, a plan
    verified up to step ``valid_until`` (each action applied once, then held: meta-action targets kept, the
    brake kept, formation keeping by the LQR where the command is applied; ``agents.tricod.execution``)."""

    episode: Count
    step: Count
    actions: Annotated[list[CommandEntry], Meta(min_length=1, max_length=MAX_CAVS)]
    valid_until: Count = 0  # [step] the last step of the horizon the plan was checked over (0: ``step``)
    lookahead: Count = 0  # [ticks] real time: decided on the scene advanced this far (the command lag; 0: as sent)
    mode: Literal[MODES] = "S2"
    replaced: list[Replacement] = []
    stand_ins: list[int] = []  # CAVs whose proposal was missing
    stale: list[int] = []  # CAVs whose last proposal (of an earlier tick) was reused (real time)
    decision_ms: NonNeg = 0.0

    def __post_init__(self):
        if self.valid_until and self.valid_until < self.step:
            raise _bad("out-of-range", f"valid_until {self.valid_until} is before step {self.step}")


class Event(_Message, frozen=True):
    """Something worth a line in the log: mode switch, replaced action, fallback, agent lost/joined..."""

    episode: Count
    step: Count
    event: Annotated[str, Meta(min_length=1)]  # mode_switch | replaced_action | fallback | agent_lost | ...
    source: str = ""
    cav: Annotated[int, Meta(ge=-1, le=MAX_CAVS - 1)] = -1
    detail: dict = {}


class EpisodeSummary(_Message, frozen=True):
    episode: Count
    metrics: dict
    counters: dict = {}


class StreamEnd(_Message, frozen=True):
    """A publisher's last sequence number per key, sent when it closes (loss at the end of a stream)."""

    source: str
    last_seq: dict[str, Annotated[int, Meta(ge=0)]]  # full key -> last sequence number
    episode_starts: dict[str, list[Annotated[list[int], Meta(min_length=2, max_length=2)]]] = {}
    # full key -> [[episode, first sequence number], ...]


MESSAGE_TYPES = {c.__name__: c for c in (WorldState, LocalObs, Proposal, Command, Event, EpisodeSummary,
                                          StreamEnd)}
TOPICS = {  # key expression under tricod/<run_id> -> (message, who publishes -> who subscribes)
    "world/state": ("WorldState", "world -> coordinator"),
    "world/obs/<vid>": ("LocalObs", "world -> agent <vid>"),
    "agent/<vid>/proposal": ("Proposal", "agent <vid> -> coordinator"),
    "coord/command": ("Command", "coordinator -> world"),
    "events": ("Event", "any -> launcher, recorder"),
    "world/summary": ("EpisodeSummary", "world -> launcher"),
    "streams/<role>/<id>": ("StreamEnd", "any -> any"),
}
_ENCODER = msgspec.json.Encoder()
_DECODER = msgspec.json.Decoder(Union[tuple(MESSAGE_TYPES.values())])


def json_schemas() -> dict[str, dict]:
    """The JSON Schema (draft 2020-12) of every message, generated from these definitions (no second description):
    message name -> a self-contained schema.  What it cannot express is in ``__post_init__`` (docs/protocol.md)."""
    refs, defs = msgspec.json.schema_components(MESSAGE_TYPES.values(), ref_template="#/$defs/{name}")
    return {name: {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": f"tricod-bench/{name}.json",
                   "title": name, **ref, "$defs": defs} for name, ref in zip(MESSAGE_TYPES, refs)}


# ------------------------------------------------------------------ encoding
def stamp(msg, seq: int):
    """A copy of ``msg`` with sequence number and send time set."""
    return msgspec.structs.replace(msg, seq=seq, t_send=time.time())


def encode(msg) -> bytes:
    return _ENCODER.encode(msg)


def fields(msg) -> dict:
    """A message's fields as a dict (shallow)."""
    return msgspec.structs.asdict(msg)


def _reason(text: str) -> str:
    """The rejection reason of a msgspec validation error message."""
    for r in REASONS:  # raised by a __post_init__ rule
        if text.startswith(r + ":"):
            return r
    if "`$.v`" in text:
        return "version"
    if "`$.type`" in text or "field `type`" in text:
        return "unknown-type"
    if text.startswith("Expected `object`, got") and " - at " not in text:
        return "malformed"  # the payload is JSON but not an object
    if "length" not in text and any(op in text for op in (">=", "<=", "` > ", "` < ", "out of range")):
        return "out-of-range"
    return "invalid-field"


def decode(payload: bytes, expect: type | tuple | None = None):
    """Validate and decode one message; raises ``DecodeError`` naming the reason and field."""
    try:
        msg = _DECODER.decode(payload)
    except msgspec.ValidationError as exc:
        text = str(exc)
        reason = _reason(text)
        raise DecodeError(reason, text.split(": ", 1)[1] if text.startswith(reason + ":") else text) from None
    except msgspec.DecodeError as exc:
        raise DecodeError("malformed", f"not JSON ({exc})") from None
    if expect is not None:
        allowed = expect if isinstance(expect, tuple) else (expect,)
        if type(msg) not in allowed:
            raise DecodeError("unexpected-type",
                              f"{type(msg).__name__} where {[c.__name__ for c in allowed]} expected")
    return msg
