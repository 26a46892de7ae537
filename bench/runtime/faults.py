"""Seeded fault injection on publishing, and its detection on receiving.

Zenoh's own config filters cannot drop or delay at random, so faults are our wrapper
around ``Bus.publish``.  A plan (``configs/faults/*.yaml``) lists rules per key pattern
(relative to ``tricod/<run_id>/``, ``fnmatch`` style)::

    seed: 7
    rules:
      - {key: "world/obs/*", drop: 0.1}
      - {key: "agent/*/proposal", duplicate: 0.05, reorder: 0.05, delay_ms: 5}

A key gets the first rule whose pattern matches it; two rules of the same pattern are refused (put their faults
in one rule).

Detected kinds use the same names as injected ones.  Kinds: ``drop`` (not sent; also a Gilbert-Elliott burst's
loss), ``duplicate`` (sent twice), ``reorder`` (held back and sent after the next message on the key), ``delay``
(sent later: ``delay_ms`` + jitter + heavy tail + the rate limit's queue, ``bench.runtime.link_model``; jitter
reorders messages too, which receivers detect and the injector does not count), ``corrupt``
(a byte replaced by 0xFF, which no JSON decoder accepts).  A reorder is counted when the
later message has gone out first; a held message flushed at close, in order, is not one.  Receivers detect loss,
duplication and reordering from the per-key sequence numbers and corruption by
validation (``SequenceTracker``); publishers announce their last sequence numbers at the
end of a stream so that a loss at the very end is detected too.
"""

from __future__ import annotations

import bisect
import fnmatch
import threading
import zlib
from collections import Counter
from pathlib import Path

import numpy as np

from bench.runtime.link_model import DelayLine, LinkState  # noqa: F401 - DelayLine re-exported
from world.config_files import CONFIG_DIR
from world.typed_config import Config, ConfigError, Range, load, read_yaml

KINDS = ("drop", "duplicate", "reorder", "delay", "corrupt")


class FaultRule(Config):
    key: str
    drop: Range(float, 0.0, 1.0) = 0.0
    duplicate: Range(float, 0.0, 1.0) = 0.0
    reorder: Range(float, 0.0, 1.0) = 0.0
    corrupt: Range(float, 0.0, 1.0) = 0.0
    delay_ms: Range(float, 0.0, 60000.0) = 0.0
    # the radio link's model (bench.runtime.link_model): jitter, heavy tail, Gilbert-Elliott bursts, rate
    jitter_ms: Range(float, 0.0, 10000.0) = 0.0  # sd of a normal jitter
    tail_p: Range(float, 0.0, 1.0) = 0.0  # share of messages delayed by the tail
    tail_ms: Range(float, 0.0, 10000.0) = 0.0  # the tail's scale (Pareto)
    burst_enter: Range(float, 0.0, 1.0) = 0.0  # P(good -> bad) per message
    burst_leave: Range(float, 0.0, 1.0) = 1.0  # P(bad -> good) per message
    burst_drop: Range(float, 0.0, 1.0) = 0.0  # loss in the bad state
    rate_kbps: Range(float, 0.0, 1e7) = 0.0  # link rate (0: unlimited)

    def validate(self) -> None:
        if self.drop + self.duplicate + self.reorder + self.corrupt > 1.0:
            raise ConfigError(f"rule {self.key!r}: drop + duplicate + reorder + corrupt exceeds 1")
        if (self.tail_p > 0.0) != (self.tail_ms > 0.0):
            raise ConfigError(f"rule {self.key!r}: tail_p and tail_ms go together (tail_p {self.tail_p}, "
                              f"tail_ms {self.tail_ms})")
        if self.burst_enter > 0.0 and (self.burst_drop <= 0.0 or self.burst_leave <= 0.0):
            raise ConfigError(f"rule {self.key!r}: burst_enter {self.burst_enter} needs burst_drop > 0 and "
                              f"burst_leave > 0 (got {self.burst_drop}, {self.burst_leave})")

    @property
    def delays(self) -> bool:
        return self.delay_ms > 0.0 or self.jitter_ms > 0.0 or self.tail_p > 0.0 or self.rate_kbps > 0.0


class HostLink(Config):
    """A link profile's packet-level part, applied to a host's interface by ``bench deploy`` (root): a token bucket
    (tc tbf) and random packet loss (nftables); the bus leaves it alone."""

    rate_kbit: Range(float, 0.0, 1e8) = 0.0  # 0: no rate limit
    loss: Range(float, 0.0, 1.0) = 0.0  # share of packets dropped on the way out


class FaultPlan(Config):
    seed: int = 0
    rules: tuple[FaultRule, ...] = ()
    host: HostLink = HostLink()
    description: str = ""  # a link profile's: what it emulates
    sources: tuple[str, ...] = ()  # ... and where its figures come from (or "assumed")

    def validate(self) -> None:
        keys = [r.key for r in self.rules]
        for i, k in enumerate(keys):
            if k in keys[:i]:
                raise ConfigError(f"key 'rules': rules {keys.index(k)} and {i} are both for {k!r}: a key gets the "
                                  "first rule that matches it; put their faults in one rule")


def fault_file(name_or_path: str | Path) -> Path:
    """A fault plan's file: a path, or the name of a shipped link profile (``configs/links/<name>.yaml``) or fault
    plan (``configs/faults/<name>.yaml``)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    for kind in ("links", "faults"):
        if (CONFIG_DIR / kind / f"{p}.yaml").is_file():
            return CONFIG_DIR / kind / f"{p}.yaml"
    known = sorted(f.stem for kind in ("links", "faults") for f in (CONFIG_DIR / kind).glob("*.yaml"))
    raise ConfigError(f"--faults {name_or_path}: no such file, and not a shipped link profile or fault plan ({known})")


def load_faults(path: str | Path) -> FaultPlan:
    p = fault_file(path)
    return load(FaultPlan, read_yaml(p), source=p)


def _rel(key: str) -> str:
    """A key relative to the run prefix ``tricod/<run_id>/``."""
    return key.split("/", 2)[2] if key.count("/") >= 2 else key


def _nest(counts: Counter) -> dict:
    """``{(a, b, kind): n}`` -> ``{a: {b: {kind: n}}}`` (zero counts left out); ``a`` as a string."""
    out: dict = {}
    for (a, b, kind), n in sorted(counts.items(), key=lambda kv: (str(kv[0][0]), kv[0][1], kv[0][2])):
        if n:
            out.setdefault(str(a), {}).setdefault(b, {})[kind] = n
    return out


def _by_key(counts: Counter) -> dict:
    """``{(episode, key, kind): n}`` -> ``{key: {kind: n}}`` summed over episodes."""
    out: Counter = Counter()
    for (_ep, k, kind), n in counts.items():
        out[(k, kind)] += n
    res: dict = {}
    for (k, kind), n in sorted(out.items()):
        if n:
            res.setdefault(k, {})[kind] = n
    return res


class FaultInjector:
    """Applies a plan to one publisher (its own seeded stream of random draws).  Counts are kept per
    episode, key and kind (``injected_by_episode``), so that a campaign can pair each episode's faults
    with what the receivers detected in it."""

    def __init__(self, plan: FaultPlan, seed_key: str):
        self.plan = plan
        self.rng = np.random.default_rng([plan.seed, zlib.crc32(seed_key.encode())])
        self.counts: Counter = Counter()  # (episode, relative key, kind) -> n
        self._held: dict[str, tuple[bytes, int]] = {}
        self._lock = threading.Lock()
        self.link = LinkState()

    def rule_for(self, key: str) -> FaultRule | None:
        rel = _rel(key)
        for r in self.plan.rules:
            if fnmatch.fnmatchcase(rel, r.key):
                return r
        return None

    def apply(self, key: str, payload: bytes, send, send_later, episode: int = -1) -> None:
        """Deliver ``payload`` (a message of ``episode``) on ``key`` through ``send(payload)`` /
        ``send_later(delay_s, payload)``."""
        rule = self.rule_for(key)
        if rule is None:
            self._release_held(key, send)
            send(payload)
            return
        with self._lock:
            u = float(self.rng.random())
            corrupt_at = int(self.rng.integers(len(payload))) if payload else 0
            burst_lost = self.link.lost_in_burst(rule, key, self.rng)
            delay = self.link.delay_s(rule, len(payload), self.rng) if rule.delays else 0.0
        edges = np.cumsum([rule.drop, rule.duplicate, rule.reorder, rule.corrupt])
        rel = _rel(key)
        if burst_lost or u < edges[0]:
            self.counts[(episode, rel, "drop")] += 1
            return
        out = [payload]
        if u < edges[1]:
            self.counts[(episode, rel, "duplicate")] += 1
            out = [payload, payload]
        elif u < edges[2]:
            if key not in self._held:
                self._held[key] = (payload, episode)  # sent after the next message on this key
                return
        elif u < edges[3]:
            # a held message must not be overtaken by an unreadable one (nobody could tell): send it first
            held = self._held.pop(key, None)
            if held is not None:
                send(held[0])
            self.counts[(episode, rel, "corrupt")] += 1
            b = bytearray(payload)
            b[corrupt_at] = 0xFF
            out = [bytes(b)]
        for p in out:
            if delay > 0.0:
                self.counts[(episode, rel, "delay")] += 1
                send_later(delay, p)
            else:
                send(p)
        self._release_held(key, send)

    def _release_held(self, key: str, send) -> None:
        held = self._held.pop(key, None)
        if held is not None:  # a later message went first: that is the reordering
            self.counts[(held[1], _rel(key), "reorder")] += 1
            send(held[0])

    def flush(self, send_for_key) -> None:
        """At close: held messages go out late but in order (no reordering happened)."""
        for key in list(self._held):
            send_for_key(key, self._held.pop(key)[0])

    def _detectable(self) -> Counter:
        return Counter({k: n for k, n in self.counts.items() if k[2] != "delay"})

    def injected(self) -> dict:
        """Counts per kind that receivers can detect (a delay is reported apart: ``delayed``)."""
        total: Counter = Counter()
        for (_ep, _k, kind), n in self._detectable().items():
            total[kind] += n
        return {k: v for k, v in total.items() if v}

    def injected_by_key(self) -> dict:
        """``{relative key: {kind: n}}``."""
        return _by_key(self._detectable())

    def injected_by_episode(self) -> dict:
        """``{episode: {relative key: {kind: n}}}`` (episode as a string; -1: a message without one)."""
        return _nest(self._detectable())

    def delayed(self) -> int:
        return int(sum(n for (_ep, _k, kind), n in self.counts.items() if kind == "delay"))


class SequenceTracker:
    """Loss, duplication, reordering and corruption per key, from sequence numbers.

    Every missing sequence number is kept with what it turned out to be (``drop``, ``corrupt``:
    a rejected message fills the next gap, ``reorder``: it came late), each duplicate with its
    number, so that each fault is attributed to the episode of the message it hit: by the
    publisher's announced episode boundaries (``StreamEnd.episode_starts``) where known, else by
    the first sequence number this receiver saw of each episode.
    """

    def __init__(self):
        self.last: dict[str, int] = {}
        self.seen: dict[str, set] = {}
        self.missing: dict[str, dict[int, str]] = {}  # key -> {seq: drop | corrupt | reorder}
        self.dups: dict[str, Counter] = {}  # key -> {seq: n}
        self.pending: Counter = Counter()  # rejected (corrupt) messages per key not yet placed in a gap
        self.announced: dict[str, int] = {}  # the publishers' final sequence numbers
        self.starts: dict[str, list] = {}  # key -> [[episode, first seq], ...] as the publisher announced
        self.seen_starts: dict[str, dict] = {}  # key -> {episode: lowest seq seen}
        self._lock = threading.Lock()

    def corrupt(self, key: str) -> None:
        with self._lock:
            self.pending[key] += 1

    def _gap(self, key: str, lo: int, hi: int) -> None:
        miss = self.missing.setdefault(key, {})
        for s in range(lo, hi + 1):
            if self.pending[key] > 0:
                self.pending[key] -= 1
                miss[s] = "corrupt"
            else:
                miss[s] = "drop"

    def _restarted(self, key: str) -> None:
        """A restarted publisher numbers its messages from 1 again: what was counted on ``key`` so far
        stays, as ``key#1`` (``#2``, ...), and the new publisher's stream starts afresh (else each of its
        first messages would be taken for a duplicate of its predecessor's and discarded)."""
        n = 1 + sum(k.startswith(key + "#") for k in self.last)
        old = f"{key}#{n}"
        for d in (self.last, self.seen, self.missing, self.dups, self.seen_starts):
            if key in d:
                d[old] = d.pop(key)

    def observe(self, key: str, seq: int, episode: int = -1) -> str:
        with self._lock:
            if seq == 1 and 1 in self.seen.get(key, ()) and self.last.get(key, 0) > 1:
                self._restarted(key)  # (an injected duplicate of 1 comes right after it; a late 1 was not seen)
            seen = self.seen.setdefault(key, set())
            if seq in seen:
                self.dups.setdefault(key, Counter())[seq] += 1
                return "duplicate"
            seen.add(seq)
            firsts = self.seen_starts.setdefault(key, {})
            if seq < firsts.get(episode, seq + 1):
                firsts[episode] = seq
            last = self.last.get(key, 0)
            if seq > last:
                self._gap(key, last + 1, seq - 1)
                self.last[key] = seq
                return "ok"
            miss = self.missing.setdefault(key, {})
            if miss.get(seq) == "corrupt":  # the rejected message was another one: it fills a later gap
                self.pending[key] += 1
            miss[seq] = "reorder"  # counted missing when the gap opened
            return "reordered"

    def end_of_stream(self, key: str, last_seq: int, episode_starts: list | None = None) -> None:
        """The publisher's final sequence number (and its episode boundaries): what has not arrived by
        the time the counts are read was lost.  (The announcement comes on another key, so through
        another subscriber's thread: it may be handled before the stream's last messages are.)"""
        with self._lock:
            self.announced[key] = max(last_seq, self.announced.get(key, 0))
            if episode_starts:
                self.starts[key] = sorted([int(s), int(e)] for e, s in episode_starts)

    def _episode_of(self, key: str, seq: int) -> int:
        starts = self.starts.get(key) or sorted([s, e] for e, s in self.seen_starts.get(key, {}).items())
        i = bisect.bisect_right(starts, [seq, float("inf")]) - 1
        return int(starts[i][1]) if i >= 0 else (int(starts[0][1]) if starts else -1)

    def _counts(self) -> Counter:
        """``{(episode, relative key, kind): n}`` with the announced tails."""
        out: Counter = Counter()
        with self._lock:
            for key, miss in self.missing.items():
                for s, kind in miss.items():
                    out[(self._episode_of(key, s), _rel(key), kind)] += 1
            for key, c in self.dups.items():
                for s, n in c.items():
                    out[(self._episode_of(key, s), _rel(key), "duplicate")] += n
            pending = Counter(self.pending)
            for key, final in self.announced.items():
                if key not in self.last:  # a stream this receiver never had a message of: not its to judge
                    continue
                for s in range(self.last[key] + 1, final + 1):
                    kind = "corrupt" if pending[key] > 0 else "drop"
                    pending[key] -= kind == "corrupt"
                    out[(self._episode_of(key, s), _rel(key), kind)] += 1
            for key, n in pending.items():  # rejected, and no gap (yet) to place them in
                if n > 0:
                    out[(-1, _rel(key), "corrupt")] += n
        return out

    def detected(self) -> dict:
        total: Counter = Counter()
        for (_ep, _k, kind), n in self._counts().items():
            total[kind] += n
        return {k: v for k, v in total.items() if v}

    def detected_by_key(self) -> dict:
        """``{key relative to the run prefix: {kind: count}}`` for keys with a detected fault."""
        return _by_key(self._counts())

    def detected_by_episode(self) -> dict:
        """``{episode: {relative key: {kind: n}}}`` (episode as a string)."""
        return _nest(self._counts())


def fault_stats(bus) -> dict:
    """The fault counters a process writes into its stats file (injected by its publisher, detected
    by its subscribers)."""
    inj = bus.faults
    return {"faults_injected": inj.injected() if inj is not None else {},
            "faults_injected_by_key": inj.injected_by_key() if inj is not None else {},
            "faults_injected_by_episode": inj.injected_by_episode() if inj is not None else {},
            "faults_delayed": inj.delayed() if inj is not None else 0,
            "faults_detected": bus.tracker.detected(),
            "faults_detected_by_key": bus.tracker.detected_by_key(),
            "faults_detected_by_episode": bus.tracker.detected_by_episode()}
