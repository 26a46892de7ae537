"""A secured bus (bench certs): mutual TLS and access control; rogue clients are refused, the run is unaffected."""

import json
import threading
import time

import pytest
import zenoh

from bench.orchestration.launcher import RunOptions, run
from bench.runtime import protocol as P
from bench.runtime.bus import zenoh_config
from bench.runtime.security import make_profiles
from tests.conftest import free_endpoint

ROGUE_ACTIONS = [{"kind": "brake", "action": 5, "accel": 0.0}] * 3


def _rogue(profile: str, run_id: str, stop: threading.Event, seen: dict, name: str):
    """A client with a valid certificate that is not the coordinator: publishes a Command for every state."""
    s = zenoh.open(zenoh_config("client", file=profile))
    seq = [0]

    def on_state(sample):
        seen[name] = seen.get(name, 0) + 1
        try:
            st = P.decode(sample.payload.to_bytes(), P.WorldState)
        except P.DecodeError:
            return
        seq[0] += 1
        s.put(P.key(run_id, "coord", "command"),
              P.encode(P.stamp(P.Command(episode=st.episode, step=st.step, actions=ROGUE_ACTIONS), seq[0])))

    sub = s.declare_subscriber(P.key(run_id, "world", "state"), on_state)
    stop.wait(120)
    sub.undeclare()
    s.close()


@pytest.mark.timeout(240)
def test_rogue_commands_are_refused_and_the_run_is_unaffected(tmp_path):
    tls = free_endpoint().replace("tcp/", "tls/")
    profiles = tmp_path / "profiles"
    make_profiles(profiles, 3, tls)
    base = run(RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=60, endpoint=free_endpoint()))
    stop, seen, threads = threading.Event(), {}, []

    def start_rogues(group, run_id):
        for who in ("observer", "agent0"):  # read-only, and an agent that may publish only its proposal
            t = threading.Thread(target=_rogue, args=(str(profiles / f"{who}.json5"), run_id, stop, seen, who),
                                 daemon=True)
            t.start()
            threads.append(t)

    try:
        sec = run(RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=60, endpoint=tls,
                             zenoh_config=str(profiles), workdir=str(tmp_path / "work")), on_started=start_rogues)
    finally:
        stop.set()
        for t in threads:
            t.join(10)
    assert seen.get("observer", 0) > 30  # the observer reads the world ...
    assert seen.get("agent0", 0) == 0  # ... agent 0 may not (it reads only its own observation)
    world = json.loads((tmp_path / "work" / "world0.json").read_text())
    assert world["duplicate_commands"] == 0 and world["rejected"] == {}  # no rogue command reached the world
    assert sec["steps"] == 60 and sec["fallbacks"] == 0
    strip = lambda eps: [{k: v for k, v in e.items() if k != "density"} for e in eps]  # noqa: E731
    assert strip(sec["per_episode"]) == strip(base["per_episode"])  # the same episode, bit for bit


def test_a_client_without_a_certificate_of_the_run_cannot_connect(tmp_path):
    tls = free_endpoint().replace("tcp/", "tls/")
    make_profiles(tmp_path, 1, tls)
    router = zenoh.open(zenoh_config("router", file=str(tmp_path / "router.json5")))
    try:
        ok = zenoh.open(zenoh_config("client", file=str(tmp_path / "observer.json5")))
        ok.close()
        other = tmp_path / "other"
        make_profiles(other, 1, tls)  # another CA: its certificates are not this run's
        for conf in (zenoh_config("client", file=str(other / "observer.json5")),
                     zenoh_config("client", connect=[tls])):
            conf.insert_json5("connect/timeout_ms", "1500")
            conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tmp_path / "ca.pem")))
            t0 = time.time()
            with pytest.raises(zenoh.ZError, match="Unable to connect"):
                zenoh.open(conf)
            assert time.time() - t0 < 10
    finally:
        router.close()


def test_profiles_need_a_tls_endpoint(tmp_path):
    with pytest.raises(ValueError, match="tls/HOST:PORT"):
        make_profiles(tmp_path, 3, "tcp/127.0.0.1:7447")
