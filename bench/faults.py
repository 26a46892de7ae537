"""Seeded fault injection on publishing, and its detection on receiving.

Zenoh's own config filters cannot drop or delay at random, so faults are our wrapper
around ``Bus.publish``.  A plan (``configs/faults/*.yaml``) lists rules per key pattern
(relative to ``tricod/<run_id>/``, ``fnmatch`` style)::

    seed: 7
    rules:
      - {key: "world/obs/*", drop: 0.1}
      - {key: "agent/*/proposal", duplicate: 0.05, reorder: 0.05, delay_ms: 5}

Detected kinds use the same names as injected ones.  Kinds: ``drop`` (not sent), ``duplicate`` (sent twice), ``reorder`` (held back and sent
after the next message on the key), ``delay`` (sent ``delay_ms`` later), ``corrupt``
(a byte replaced by 0xFF, which no JSON decoder accepts).  A reorder is counted when the
later message has gone out first; a held message flushed at close, in order, is not one.  Receivers detect loss,
duplication and reordering from the per-key sequence numbers and corruption by
validation (``SequenceTracker``); publishers announce their last sequence numbers at the
end of a stream so that a loss at the very end is detected too.
"""

from __future__ import annotations

import fnmatch
import heapq
import threading
import time
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from world.typed_config import ConfigError, load_dataclass, read_yaml

KINDS = ("drop", "duplicate", "reorder", "delay", "corrupt")


@dataclass(frozen=True)
class FaultRule:
    key: str
    drop: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    duplicate: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    reorder: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    corrupt: float = field(default=0.0, metadata={"range": (0.0, 1.0)})
    delay_ms: float = field(default=0.0, metadata={"range": (0.0, 60000.0)})

    def validate(self) -> None:
        if self.drop + self.duplicate + self.reorder + self.corrupt > 1.0:
            raise ConfigError(f"rule {self.key!r}: drop + duplicate + reorder + corrupt exceeds 1")


@dataclass(frozen=True)
class FaultPlan:
    seed: int = 0
    rules: tuple[FaultRule, ...] = ()


def load_faults(path: str | Path) -> FaultPlan:
    p = Path(path)
    return load_dataclass(FaultPlan, read_yaml(p), source=p)


class DelayLine:
    """Delayed delivery that keeps the order of sending: one thread sends each message when it is
    due, never before one queued earlier and due no later (a timer thread per message could let a
    later message overtake an earlier one: a reordering nobody injected)."""

    def __init__(self, send):
        self._send = send  # send(key, payload)
        self._heap: list = []
        self._n = 0
        self._cv = threading.Condition()
        self._closed = False  # draining: the thread stops, drain() sends the rest
        self._drained = False  # drain() done: later messages go out at once
        self._thread: threading.Thread | None = None

    def put(self, delay_s: float, key: str, payload: bytes) -> None:
        with self._cv:
            if self._drained:  # everything queued before has gone out: nothing to overtake
                self._send(key, payload)
                return
            due = float("inf") if self._closed else time.monotonic() + delay_s  # while draining: last
            heapq.heappush(self._heap, (due, self._n, key, payload))
            self._n += 1
            if self._thread is None and not self._closed:
                self._thread = threading.Thread(target=self._run, name="delay-line", daemon=True)
                self._thread.start()
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._heap or self._heap[0][0] > time.monotonic()):
                    self._cv.wait(None if not self._heap else self._heap[0][0] - time.monotonic())
                if self._closed:
                    return
                _, _, key, payload = heapq.heappop(self._heap)
            self._send(key, payload)

    def drain(self) -> None:
        """At close: whatever is still queued goes out now, in order, after any send in progress."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        if self._thread is not None:
            self._thread.join(5.0)
        while True:  # a message put while draining queues behind the rest (sending it at once would overtake them)
            with self._cv:
                if not self._heap:
                    self._drained = True
                    return
                _, _, key, payload = heapq.heappop(self._heap)
            self._send(key, payload)


class FaultInjector:
    """Applies a plan to one publisher (its own seeded stream of random draws)."""

    def __init__(self, plan: FaultPlan, seed_key: str):
        self.plan = plan
        self.rng = np.random.default_rng([plan.seed, zlib.crc32(seed_key.encode())])
        self.counts: Counter = Counter()
        self._held: dict[str, bytes] = {}
        self._lock = threading.Lock()

    def rule_for(self, key: str) -> FaultRule | None:
        rel = key.split("/", 2)[2] if key.count("/") >= 2 else key
        for r in self.plan.rules:
            if fnmatch.fnmatchcase(rel, r.key):
                return r
        return None

    def apply(self, key: str, payload: bytes, send, send_later) -> None:
        """Deliver ``payload`` on ``key`` through ``send(payload)`` / ``send_later(delay_s, payload)``."""
        rule = self.rule_for(key)
        if rule is None:
            self._release_held(key, send)
            send(payload)
            return
        with self._lock:
            u = float(self.rng.random())
            corrupt_at = int(self.rng.integers(len(payload))) if payload else 0
        edges = np.cumsum([rule.drop, rule.duplicate, rule.reorder, rule.corrupt])
        if u < edges[0]:
            self.counts["drop"] += 1
            return
        out = [payload]
        if u < edges[1]:
            self.counts["duplicate"] += 1
            out = [payload, payload]
        elif u < edges[2]:
            if key not in self._held:
                self._held[key] = payload  # sent after the next message on this key
                return
        elif u < edges[3]:
            # a held message must not be overtaken by an unreadable one (nobody could tell): send it first
            held = self._held.pop(key, None)
            if held is not None:
                send(held)
            self.counts["corrupt"] += 1
            b = bytearray(payload)
            b[corrupt_at] = 0xFF
            out = [bytes(b)]
        for p in out:
            if rule.delay_ms > 0:
                self.counts["delay"] += 1
                send_later(rule.delay_ms / 1000.0, p)
            else:
                send(p)
        self._release_held(key, send)

    def _release_held(self, key: str, send) -> None:
        held = self._held.pop(key, None)
        if held is not None:  # a later message went first: that is the reordering
            self.counts["reorder"] += 1
            send(held)

    def flush(self, send_for_key) -> None:
        """At close: held messages go out late but in order (no reordering happened)."""
        for key in list(self._held):
            send_for_key(key, self._held.pop(key))

    def injected(self) -> dict:
        """Counts per kind that receivers can detect (a delay is reported apart: ``delayed``)."""
        return {k: v for k, v in self.counts.items() if k != "delay" and v}

    def delayed(self) -> int:
        return int(self.counts.get("delay", 0))


class SequenceTracker:
    """Loss, duplication and reordering per key, from sequence numbers."""

    def __init__(self):
        self.last: dict[str, int] = {}
        self.seen: dict[str, set] = {}
        self.per_key: dict[str, Counter] = {}  # counts per kind, per key
        self.unexplained: Counter = Counter()  # corrupt messages per key: they leave a gap too
        self.announced: dict[str, int] = {}  # the publishers' final sequence numbers
        self._lock = threading.Lock()

    def corrupt(self, key: str) -> None:
        with self._lock:
            self._count(key, "corrupt", 1)
            self.unexplained[key] += 1

    def _count(self, key: str, kind: str, n: int) -> None:
        self.per_key.setdefault(key, Counter())[kind] += n

    def _gap(self, key: str, gap: int) -> None:
        explained = min(gap, self.unexplained[key])
        self.unexplained[key] -= explained
        if gap > explained:
            self._count(key, "drop", gap - explained)

    def observe(self, key: str, seq: int) -> str:
        with self._lock:
            seen = self.seen.setdefault(key, set())
            last = self.last.get(key)
            if seq in seen:
                self._count(key, "duplicate", 1)
                return "duplicate"
            seen.add(seq)
            if last is None:
                self.last[key] = seq
                if seq > 1:
                    self._gap(key, seq - 1)
                return "ok"
            if seq > last:
                self._gap(key, seq - last - 1)
                self.last[key] = seq
                return "ok"
            self._count(key, "reorder", 1)  # it was counted as a drop when the gap opened
            self._count(key, "drop", -1)
            return "reordered"

    def end_of_stream(self, key: str, last_seq: int) -> None:
        """The publisher's final sequence number: what has not arrived by the time the counts are read
        was lost.  (The announcement comes on another key, so through another subscriber's thread: it
        may be handled before the stream's last messages are.)"""
        with self._lock:
            self.announced[key] = max(last_seq, self.announced.get(key, 0))

    def _with_tails(self) -> dict[str, Counter]:
        out = {k: Counter(c) for k, c in self.per_key.items()}
        for key, final in self.announced.items():
            if key not in self.last:  # a stream this receiver never had a message of: not its to judge
                continue
            tail = final - self.last[key] - self.unexplained[key]
            if tail > 0:
                out.setdefault(key, Counter())["drop"] += tail
        return out

    def detected(self) -> dict:
        total: Counter = Counter()
        for c in self.detected_by_key().values():
            total.update(c)
        return dict(total)

    def detected_by_key(self) -> dict:
        """``{key relative to the run prefix: {kind: count}}`` for keys with a detected fault."""
        with self._lock:
            out = {k.split("/", 2)[-1]: {kind: n for kind, n in c.items() if n} for k, c in self._with_tails().items()}
        return {k: v for k, v in out.items() if v}
