"""Decoders fuzzed on a live run: 10,000 random and mutated payloads on every key; no process crashes, each
rejection is counted by its reason."""

import json
import random
import sys
import threading
from collections import Counter

import zenoh

from bench.orchestration.launcher import RunOptions, run
from bench.runtime import protocol as P
from bench.runtime.bus import Bus, zenoh_config

N_MESSAGES = 10_000


def _mutations(template: bytes, rnd: random.Random) -> bytes:
    kind = rnd.randrange(6)
    if kind == 0:  # random bytes
        return bytes(rnd.randrange(256) for _ in range(rnd.randrange(0, 120)))
    if kind == 1:  # flipped bytes
        b = bytearray(template)
        for _ in range(rnd.randrange(1, 6)):
            b[rnd.randrange(len(b))] = rnd.randrange(256)
        return bytes(b)
    if kind == 2:  # truncated
        return template[:rnd.randrange(len(template))]
    d = json.loads(template)
    if kind == 3:  # a field of the wrong type, missing, or out of range
        k = rnd.choice([k for k in d if k not in ("v", "type")])
        choice = rnd.randrange(3)
        if choice == 0:
            d[k] = rnd.choice(["x", None, [1, 2], {"a": 1}, True])
        elif choice == 1:
            del d[k]
        else:
            d[k] = rnd.choice([-1, -10 ** 9, 10 ** 12, 1e308])
    elif kind == 4:  # another schema version or type
        d[rnd.choice(["v", "type"])] = rnd.choice([99, "Nope", "Event", "Command", "Proposal", 0])
    else:  # not an object
        return json.dumps(rnd.choice([[d], 3, "text", None])).encode()
    return json.dumps(d).encode()


def fuzz(endpoint: str, run_id: str, templates: dict, seed: int = 0) -> Counter:
    """Put N_MESSAGES invalid payloads on the run's keys; the rejections each subscriber must count."""
    rnd = random.Random(seed)
    s = zenoh.open(zenoh_config("client", connect=[endpoint]))
    expected: Counter = Counter()
    subscribers = {"streams/fuzz/0": 5}  # every process watches stream ends
    try:
        sent = 0
        while sent < N_MESSAGES:
            key, (template, typ) = rnd.choice(sorted(templates.items()))
            payload = _mutations(template, rnd)
            try:
                P.decode(payload, expect=typ)
                continue  # still valid: not a fuzz message (it would steer the run)
            except P.DecodeError as exc:
                expected[exc.reason] += subscribers.get(key, 1)
            s.put(P.key(run_id, *key.split("/")), payload, congestion_control=zenoh.CongestionControl.BLOCK)
            sent += 1
    finally:
        s.close()
    return expected


def test_ten_thousand_bad_messages_on_every_key_crash_nothing(endpoint):
    obs = P.encode(P.LocalObs(episode=0, step=1, vid=0, obs=[[0.0] * 6] * 10, seq=1))
    templates = {
        "coord/command": (P.encode(P.Command(episode=0, step=1, actions=[{"kind": "meta", "action": 4,
                                                                          "accel": 0.0}] * 3, seq=1)), P.Command),
        "agent/0/proposal": (P.encode(P.Proposal(episode=0, step=1, vid=0, kind="probs", probs=[0.2] * 5, seq=1)),
                             P.Proposal),
        "agent/2/proposal": (P.encode(P.Proposal(episode=0, step=1, vid=2, kind="probs", probs=[0.2] * 5, seq=1)),
                             P.Proposal),
        "world/obs/1": (obs, P.LocalObs),
        "streams/fuzz/0": (P.encode(P.StreamEnd(source="fuzz/0", last_seq={"k": 3}, seq=1)), P.StreamEnd),
    }
    state = {}

    def start(group, run_id):
        ready, first = threading.Event(), []

        def on_state(sample):
            first.append(sample.payload.to_bytes())
            ready.set()
        s = zenoh.open(zenoh_config("client", connect=[endpoint]))
        sub = s.declare_subscriber(P.key(run_id, "world", "state"), on_state)
        assert ready.wait(60), "no world state: the run did not start"
        sub.undeclare()
        s.close()
        templates["world/state"] = (first[0], P.WorldState)  # a real one
        state["expected"] = fuzz(endpoint, run_id, templates)

    s = run(RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=450, endpoint=endpoint),
            on_started=start)
    # the whole episode ran (an unplanned exit of any process would have stopped the run with an error)
    assert s["steps"] == 450 and s["fallbacks"] == 0
    got = Counter(s["rejected_by_reason"])
    assert sum(state["expected"].values()) >= N_MESSAGES
    assert got == state["expected"], (got, state["expected"])
    assert set(got) <= set(P.REASONS) and len(got) >= 4
    print("rejections by reason:", dict(sorted(got.items())))


def test_rejections_counted_exactly_from_concurrent_subscriber_threads():
    # each subscriber calls back on its own thread; a reason's first count goes through Counter.__missing__, where
    # a thread switch lost one of 5,500 counts in a CI run of the test above (unlocked: 10 of 40,000 lost here)
    bus = object.__new__(Bus)  # the counting alone, no session
    bus._lock, bus.rejected = threading.Lock(), Counter()
    barrier = threading.Barrier(8)

    def work():
        barrier.wait()
        for i in range(5000):
            bus.reject(f"reason-{i}")

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert sum(bus.rejected.values()) == 8 * 5000 and set(bus.rejected.values()) == {8}
