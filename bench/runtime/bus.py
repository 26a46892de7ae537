"""Zenoh plumbing: sessions, typed publishers/subscribers with validation, liveliness.

Every leaf process joins through one router (a Python session in router mode), multicast
scouting off.  ``links="direct"`` (the bench's processes by default): the process is a Zenoh
*peer* that connects to the router and, told of the others by the router's gossip, to each of
them, so a message takes one hop; ``"routed"`` (observers, tests, and every process of a run
with a Zenoh config file, whose access control the router enforces): a *client* of the router,
every message through it.  ``Bus.subscribe`` decodes and validates every sample; a bad
one is counted in ``Bus.rejected`` (by reason) and logged, never raised.  Publishing
goes through ``Bus.publish``, where fault injection hooks in (``bench.runtime.faults``).
"""

from __future__ import annotations

import json
import logging
import os
import threading
from collections import Counter
from typing import Callable

import zenoh

from bench.runtime import protocol
from bench.runtime.faults import DelayLine, SequenceTracker
from bench.runtime.node_common import DEFAULT_ENDPOINT, LINKS  # noqa: F401 - DEFAULT_ENDPOINT re-exported
from bench.runtime.node_common import zenoh_file as _profile
from world.typed_config import ConfigError

log = logging.getLogger("tricod.bus")


def load_zenoh_file(path: str) -> zenoh.Config:
    """A Zenoh config file (json5, as ``zenohd --config``), with an error naming the file."""
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:  # noqa: BLE001 - zenoh raises its own error types; name the file
        raise ValueError(f"--zenoh-config {path}: not a valid Zenoh config ({exc})") from None


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """``zenoh.open``, with an error naming ``ZENOH_RUNTIME`` where Zenoh cannot start the runtime it describes
    (Zenoh panics there, with a message that names neither the variable nor its value)."""
    try:
        return zenoh.open(conf)
    except BaseException as exc:
        runtime = os.environ.get("ZENOH_RUNTIME")
        if runtime is None or type(exc).__name__ != "PanicException":
            raise
        raise ConfigError(f"environment variable ZENOH_RUNTIME={runtime!r}: Zenoh cannot start this runtime ({exc}); "
                          "give a RON runtime configuration such as \"()\" (Zenoh's default), or unset it") from None


def zenoh_config(mode: str, connect: list[str] | None = None, listen: list[str] | None = None,
                 lease_ms: int | None = None, file: str | None = None) -> zenoh.Config:
    """The session config of a bench process.  ``file`` (json5) is the base: TLS, access control,
    timeouts and anything else come from it; the bench sets the mode, turns multicast scouting off,
    and sets the connect (listen) endpoints where the file gives none."""
    conf = load_zenoh_file(file) if file else zenoh.Config()
    default = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    for key, value in (("connect/endpoints", connect), ("listen/endpoints", listen)):
        if value and conf.get_json(key) == default.get_json(key):  # the file leaves them at Zenoh's default
            conf.insert_json5(key, json.dumps(value))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/delay", "0")
    if lease_ms:
        conf.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    return conf


def peer_listen(endpoint: str) -> str:
    """Where a direct-links process listens for its peers: any free port on the router's loopback when
    the router is local, else on every interface (the other hosts reach it at its own address)."""
    proto, _, rest = endpoint.partition("/")
    host = rest.rsplit(":", 1)[0]
    local = host in ("127.0.0.1", "localhost", "[::1]")
    return f"{proto}/{host if local else '0.0.0.0'}:0"


def session_config(endpoint: str, links: str, lease_ms: int | None = None, file: str | None = None) -> zenoh.Config:
    """A leaf process's session joining the router at ``endpoint``: a peer with direct links, or a client."""
    if links not in LINKS:
        raise ValueError(f"links {links!r}: choose one of {LINKS}")
    if links == "routed":
        return zenoh_config("client", connect=[endpoint], lease_ms=lease_ms, file=file)
    conf = zenoh_config("peer", connect=[endpoint], listen=[peer_listen(endpoint)], lease_ms=lease_ms, file=file)
    conf.insert_json5("scouting/gossip/enabled", "true")
    return conf


class Bus:
    """One Zenoh session (a peer with direct links, or a client) of one process, under the run prefix
    ``tricod/<run_id>``."""

    def __init__(self, endpoint: str, run_id: str, role: str, ident: str = "0", faults=None,
                 zenoh_file: str | None = None, links: str = "routed"):
        self.run_id, self.role, self.ident = run_id, role, ident
        zenoh_file = _profile(zenoh_file, f"{role}{ident}" if role == "agent" else role)
        self.links = "routed" if zenoh_file else links  # a profile's access control needs every message routed
        self.session = open_session(session_config(endpoint, self.links, lease_ms=2000, file=zenoh_file))
        self.rejected: Counter = Counter()
        self.received: Counter = Counter()
        self.faults = faults  # bench.runtime.faults.FaultInjector or None

        self.tracker = SequenceTracker()
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs: list = []
        self._seq: Counter = Counter()
        self._starts: dict[str, list] = {}  # key -> [[episode, first seq], ...]: announced at close
        self.ended: set[str] = set()  # sources ("world/0") whose StreamEnd came
        self.answer_ends: set[str] = set()  # announce our streams' ends when one of these announces its own
        self._ends = threading.Condition()
        self._token = None
        self._lock = threading.Lock()
        self._pub_lock = threading.RLock()  # sequence order == put order, whichever thread publishes

        self._delays = DelayLine(self._put_safe)

    # ---------------------------------------------------------------- keys
    def key(self, *parts: str) -> str:
        return protocol.key(self.run_id, *parts)

    # -------------------------------------------------------------- publish
    def next_seq(self, key: str) -> int:
        with self._lock:
            self._seq[key] += 1
            return self._seq[key]

    def publish(self, key: str, msg) -> None:
        """Stamp ``msg`` with this key's next sequence number and the send time, encode it and put
        it on ``key`` (through fault injection)."""
        with self._pub_lock:
            seq = self.next_seq(key)
            episode = getattr(msg, "episode", -1)
            starts = self._starts.setdefault(key, [])
            if not starts or starts[-1][0] != episode:
                starts.append([episode, seq])
            payload = protocol.encode(protocol.stamp(msg, seq))
            if self.faults is not None:
                self.faults.apply(key, payload, lambda p: self._put(key, p),
                                  lambda delay, p: self._delays.put(delay, key, p), episode)
            else:
                self._put(key, payload)

    def _put_safe(self, key: str, payload: bytes) -> None:
        try:
            with self._pub_lock:
                self._put(key, payload)
        except Exception:  # the session may be closing
            pass

    def prepare(self, *keys: str) -> None:
        """Declare publishers ahead of the first message (a first put must not race its declaration)."""
        for key in keys:
            if key not in self._pubs:
                self._pubs[key] = self._declare(key)

    def _put(self, key: str, payload: bytes) -> None:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self._declare(key)
        pub.put(payload)

    def _declare(self, key: str):
        """A publisher that blocks rather than drops, and sends each message at once (express: not held
        for a batch; a tick is a handful of messages, each on the critical path)."""
        return self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)

    def put_raw(self, key: str, payload: bytes) -> None:
        self._put(key, payload)

    # ------------------------------------------------------------ subscribe
    def reject(self, reason: str) -> None:
        """Count a rejected message (each subscriber calls back on its own thread: += on a Counter is not
        atomic, and a CI run lost one of 5,500 counts)."""
        with self._lock:
            self.rejected[reason] += 1

    def subscribe(self, key: str, expect: type | tuple | None, callback: Callable) -> None:
        """``callback(msg, key)`` for each valid message of type ``expect`` on ``key``."""

        def handler(sample):
            k = str(sample.key_expr)
            try:
                msg = protocol.decode(sample.payload.to_bytes(), expect=expect)
            except protocol.DecodeError as exc:
                self.reject(exc.reason)
                self.tracker.corrupt(k)
                log.warning("%s/%s rejected a message on %s: %s", self.role, self.ident, k, exc)
                return
            with self._lock:
                self.received[type(msg).__name__] += 1
            if not isinstance(msg, protocol.StreamEnd) and \
                    self.tracker.observe(k, msg.seq, getattr(msg, "episode", -1)) == "duplicate":
                return
            try:
                callback(msg, k)
            except Exception:  # a handler bug must not kill the session thread
                log.exception("%s/%s: handler failed on %s", self.role, self.ident, k)

        self._subs.append(self.session.declare_subscriber(key, handler))

    # ------------------------------------------------------------ liveliness
    def declare_alive(self) -> None:
        self._token = self.session.liveliness().declare_token(self.key("alive", self.role, self.ident))

    def watch_alive(self, callback: Callable[[str, str, bool], None]) -> None:
        """``callback(role, ident, alive)`` on every token appearing or vanishing (with history)."""
        prefix = self.key("alive") + "/"

        def handler(sample):
            k = str(sample.key_expr)
            if not k.startswith(prefix):
                return
            parts = k[len(prefix):].split("/")
            if len(parts) != 2:
                return
            callback(parts[0], parts[1], sample.kind == zenoh.SampleKind.PUT)

        self._subs.append(self.session.liveliness().declare_subscriber(self.key("alive", "**"), handler,
                                                                       history=True))

    def watch_stream_ends(self) -> None:
        """Count losses at the end of streams from the publishers' StreamEnd messages."""

        def on_end(msg, _k):
            for key, last in msg.last_seq.items():  # kept even before the stream's first message is handled
                self.tracker.end_of_stream(key, last, msg.episode_starts.get(key))
            with self._ends:
                self.ended.add(msg.source)
                self._ends.notify_all()
            if msg.source in self.answer_ends:  # that peer is closing: tell it where our streams stand
                threading.Thread(target=self.announce_end, daemon=True).start()

        self.subscribe(self.key("streams", "**"), protocol.StreamEnd, on_end)

    def wait_end(self, source: str, timeout: float) -> bool:
        """Wait until ``source`` (e.g. "coordinator/0") has announced its streams' ends."""
        with self._ends:
            return self._ends.wait_for(lambda: source in self.ended, timeout)

    def announce_end(self) -> None:
        self._delays.drain()  # delayed messages are late, not lost
        with self._pub_lock:  # no publish from another thread in between
            if self.faults is not None:
                self.faults.flush(self._put)
            with self._lock:
                last = {k: v for k, v in self._seq.items() if "/" in k}
                starts = {k: [list(x) for x in v] for k, v in self._starts.items() if k in last}
            end = protocol.StreamEnd(source=f"{self.role}/{self.ident}", last_seq=last, episode_starts=starts)
            self._put(self.key("streams", self.role, self.ident), protocol.encode(protocol.stamp(end, 1)))

    def close(self) -> None:
        try:
            try:
                self.announce_end()
            except Exception:
                pass
            if self._token is not None:
                self._token.undeclare()
            for s in self._subs:
                try:
                    s.undeclare()
                except Exception:
                    pass
            for p in self._pubs.values():
                try:
                    p.undeclare()
                except Exception:
                    pass
        finally:
            self.session.close()
