"""Zenoh config files (json5) on every process, and runs that join a router started separately."""

import json
import subprocess
import sys
import time

import pytest

from bench.orchestration.launcher import LaunchError, RunOptions, run
from bench.orchestration.process_plan import process_commands
from bench.runtime.bus import zenoh_config
from world.typed_config import ConfigError

USER_CONFIG = """{
  // a user's own session settings, as for zenohd --config
  transport: { unicast: { max_sessions: 123 } },
}
"""


def test_a_config_file_is_the_base_and_the_bench_sets_mode_and_endpoints(tmp_path):
    f = tmp_path / "zenoh.json5"
    f.write_text(USER_CONFIG)
    conf = zenoh_config("client", connect=["tcp/127.0.0.1:7999"], file=str(f))
    assert conf.get_json("transport/unicast/max_sessions") == "123"
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7999"]
    # endpoints the file gives win over the command line's
    f.write_text('{ connect: { endpoints: ["tcp/10.0.0.1:7447"] } }')
    conf = zenoh_config("client", connect=["tcp/127.0.0.1:7999"], file=str(f))
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/10.0.0.1:7447"]
    f.write_text("{ transport: ")
    with pytest.raises(ValueError, match=f"--zenoh-config {f}: not a valid Zenoh config"):
        zenoh_config("client", file=str(f))


def test_every_process_gets_the_config_file(tmp_path):
    f = tmp_path / "zenoh.json5"
    opts = RunOptions(scenario="hil_leader_breakdown", policy="rule", zenoh_config=str(f))
    cmds = process_commands(opts, "r1", 3, tmp_path)
    assert list(cmds) == ["router", "coordinator", "agent0", "agent1", "agent2", "world"]
    for name, cmd in cmds.items():
        assert cmd[cmd.index("--zenoh-config") + 1] == str(f), name
    ext = process_commands(RunOptions(scenario="hil_leader_breakdown", router="external"), "r1", 3, tmp_path)
    assert "router" not in ext


def test_run_joins_a_router_started_separately(tmp_path, endpoint):
    f = tmp_path / "zenoh.json5"
    f.write_text(USER_CONFIG)
    router = subprocess.Popen([sys.executable, "-m", "bench.runtime.router", "--listen", endpoint, "--zenoh-config", str(f)],
                              stderr=subprocess.PIPE, text=True)
    try:
        assert "listening on" in router.stderr.readline()
        opts = RunOptions(scenario="hil_leader_breakdown", policy="rule", max_steps=40, endpoint=endpoint,
                          router="external", zenoh_config=str(f))
        s = run(opts)
        assert s["episodes"] == 1 and s["steps"] == 40 and s["fallbacks"] == 0
        assert router.poll() is None  # the bench leaves a router it did not start running
        s2 = run(opts)  # and a second run joins it again
        assert s2["steps"] == 40
    finally:
        router.terminate()
        router.wait(10)


def test_external_router_missing_or_bad_config_fail_fast(tmp_path, endpoint):
    t0 = time.time()
    with pytest.raises(LaunchError, match="--router external: no router answers at"):
        run(RunOptions(scenario="hil_leader_breakdown", policy="rule", max_steps=5, endpoint=endpoint,
                       router="external"))
    assert time.time() - t0 < 10
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(ConfigError, match=f"--zenoh-config {bad}"):
        run(RunOptions(scenario="hil_leader_breakdown", policy="rule", endpoint=endpoint, zenoh_config=str(bad)))


def test_two_benches_on_one_router_never_cross_talk(endpoint):
    """Two runs at once on one router, each under its own run id: each equals its in-process twin."""
    import threading

    from bench.runtime.inprocess import run_inprocess

    router = subprocess.Popen([sys.executable, "-m", "bench.runtime.router", "--listen", endpoint], stderr=subprocess.PIPE,
                              text=True)
    out = {}
    try:
        assert "listening on" in router.stderr.readline()

        def one(seed):
            out[seed] = run(RunOptions(scenario="human_interference", variant="cut_in_left", policy="random",
                                       max_steps=40, seed=seed, endpoint=endpoint, router="external"))
        threads = [threading.Thread(target=one, args=(s,)) for s in (3, 4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(300)
    finally:
        router.terminate()
        router.wait(10)
    assert out[3]["run_id"] != out[4]["run_id"]
    for seed in (3, 4):
        ip = run_inprocess("human_interference", variant="cut_in_left", policy="random", seed=seed, max_steps=40)
        assert out[seed]["per_episode"][0]["reward"] == ip["per_episode"][0]["reward"]
        assert out[seed]["replaced_actions"] == ip["replaced"] and out[seed]["rejected_messages"] == 0
    assert out[3]["per_episode"][0]["reward"] != out[4]["per_episode"][0]["reward"]


@pytest.mark.parametrize("runtime", ["", "(app: (worker_threads: 0))"])
def test_a_zenoh_runtime_zenoh_cannot_start_is_named_not_a_panic(runtime):
    """ZENOH_RUNTIME that Zenoh cannot parse or start: the router and an agent exit with an error naming the
    variable and its value (Zenoh itself panics with a message naming neither)."""
    import os

    env = {**os.environ, "ZENOH_RUNTIME": runtime, "RUST_BACKTRACE": "0"}
    for cmd in ([sys.executable, "-m", "bench.runtime.router", "--listen", "tcp/127.0.0.1:17931"],
                [sys.executable, "-m", "bench.cli", "agent", "--vehicle", "1", "--connect", "tcp/127.0.0.1:17931",
                 "--run-id", "r", "--policy", "rule"]):
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
        assert p.returncode == 2, p.stderr
        assert f"ZENOH_RUNTIME={runtime!r}: Zenoh cannot start this runtime" in p.stderr, p.stderr
