"""Integration tests: real router, world, agent and coordinator processes over Zenoh."""

import os
import time

import numpy as np
import pytest

from bench.orchestration.launcher import LaunchError, RunOptions, format_summary, run
from bench.runtime import protocol as P
from bench.runtime.bus import Bus
from bench.runtime.inprocess import run_inprocess
from dashboards.replay import replay
from dashboards.rrd_read import load_run
from world.typed_config import ConfigError


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def test_episode_recorded_and_equal_to_inprocess(tmp_path, endpoint):
    rec = tmp_path / "run.rrd"
    pids = []
    opts = RunOptions(scenario="hil_leader_breakdown", policy="rule", max_steps=70, record=str(rec),
                      endpoint=endpoint, seed=0)
    s = run(opts, on_started=lambda g, rid: pids.extend(g.pids()))
    assert s["episodes"] == 1 and s["steps"] == 70 and s["fallbacks"] == 0
    assert s["stand_ins"] == 0, s["latency_max_ms"]  # every proposal in time: lockstep is deterministic
    assert set(s["stage_ms"]) >= {"state_transit", "agents", "proposal_transit", "coordinator", "decide"}
    cpu = s["cpu_ms_per_tick"]  # each role's CPU from its start to its end, per tick
    assert set(cpu) == {"world", "coordinator", "agent"} and all(0 < v < 1000 for v in cpu.values()), cpu
    r = load_run(rec)
    # a world state for every step (0 = the initial state) and the coordinator's events
    assert list(r.steps) == list(range(71))
    # the run's metadata as recording properties
    p = r.properties
    assert (p["scenario"], p["policy"], p["seeds"], p["id"]) == ("hil_leader_breakdown", "rule", "0", s["run_id"])
    assert p["commit"] == "unknown" or len(p["commit"].split("+")[0]) == 40
    assert any("mode_switch" in t for _, t in r.events)
    assert {"/world/vehicles", "/coord/mode", "/cav/0/speed", "/platoon/vehicles"} <= r.entities
    # the summary says what happened: the outcome line, cleared beside passed
    ep = s["per_episode"][0]
    assert isinstance(ep["cleared"], bool) and ep["outcome"] and ep["outcome"] in format_summary(s)
    # lockstep determinism: the in-process pipeline gives the same trajectory, step by step
    ip = run_inprocess("hil_leader_breakdown", seed=0, policy="rule", max_steps=70, keep_trace=True)
    tr = ip["traces"][0]
    for k in ("x", "y", "vx"):
        assert np.array_equal(getattr(tr, k), r.state[k]), k
    assert ip["per_episode"][0]["reward"] == s["per_episode"][0]["reward"]
    assert not any(_alive(p) for p in pids)


def test_random_policy_determinism_two_runs(endpoint):
    a = run(RunOptions(scenario="human_interference", variant="cut_in_left", policy="random", max_steps=40,
                       endpoint=endpoint, seed=5, projection="priority"))
    ip = run_inprocess("human_interference", variant="cut_in_left", policy="random", seed=5, max_steps=40)
    assert a["per_episode"][0]["reward"] == ip["per_episode"][0]["reward"]
    assert a["replaced_actions"] == ip["replaced"]


def test_sigkill_agent_mid_episode(endpoint):
    pids, killed = [], {}

    def killer(group, run_id):
        pids.extend(group.pids())
        watch["bus"] = bus = Bus(endpoint, run_id, "test", "0")

        def on_state(msg, _k):
            if msg.step >= 30 and "pid" not in killed:
                p = group.procs["agent1"]
                killed["pid"], killed["step"] = p.pid, msg.step
                group.kill("agent1")
        bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)

    watch = {}
    try:
        s = run(RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=150, endpoint=endpoint),
                on_started=killer)
    finally:
        if "bus" in watch:
            watch["bus"].close()
    assert "pid" in killed
    assert s["steps"] == 150, "the episode continues after the agent died"
    assert s["stand_ins"] > 0  # the coordinator stood in for the dead agent
    assert s["agents_lost"] >= 1
    assert s["collision_rate"] == 0.0
    time.sleep(0.5)
    assert not any(_alive(p) for p in pids), "no process may be left running"


def test_bad_scenario_fails_before_start(endpoint):
    with pytest.raises(ConfigError, match="nope"):
        run(RunOptions(scenario="nope", endpoint=endpoint))
    with pytest.raises(ConfigError, match="policy"):
        run(RunOptions(scenario="traffic_accident", policy="magic", endpoint=endpoint))


def test_failed_start_is_reported(endpoint):
    with pytest.raises(LaunchError, match="world server exited"):
        run(RunOptions(scenario="traffic_accident", policy="rule", external_agents=[2], join_timeout=3.0,
                       endpoint=endpoint))


def test_malformed_messages_on_every_key_are_rejected_and_counted(endpoint):
    bad = [b"\x00garbage", b'{"v": 1, "type": "Command", "episode": 0', b'{"v": 7, "type": "Command"}',
           b'{"v": 1, "type": "Proposal", "episode": 0, "step": 1, "vid": 0, "probs": [2, 0, 0, 0, 0]}']
    sent = {}

    def inject(group, run_id):
        watch["bus"] = bus = Bus(endpoint, run_id, "test", "0")

        def on_state(msg, _k):
            if msg.step == 10 and not sent:
                keys = [bus.key("world", "state"), bus.key("world", "obs", 0), bus.key("agent", 1, "proposal"),
                        bus.key("coord", "command"), bus.key("world", "obs", 2)]
                for k in keys:
                    for payload in bad:
                        bus.put_raw(k, payload)
                sent["n"] = len(keys) * len(bad)
        bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)

    watch = {}
    try:
        s = run(RunOptions(scenario="human_interference", policy="rule", max_steps=60, endpoint=endpoint),
                on_started=inject)
    finally:
        if "bus" in watch:
            watch["bus"].close()
    assert sent["n"] == 20
    assert s["steps"] == 60 and s["fallbacks"] == 0  # nobody crashed, nothing was lost
    r = s["rejected_by_reason"]
    # state: coordinator; obs/0, obs/2: agents 0 and 2; proposal: coordinator; command: world
    assert r.get("malformed", 0) == 10 and r.get("version", 0) == 5
    assert r.get("out-of-range", 0) + r.get("unexpected-type", 0) == 5
    assert s["rejected_messages"] == 20


def test_realtime_mode_runs_at_the_tick_rate(endpoint):
    t0 = time.time()
    s = run(RunOptions(scenario="human_interference", policy="rule", mode="realtime", max_steps=45,
                       endpoint=endpoint))
    assert s["steps"] == 45
    # after the first world state (startup_s) the world ticked 45 times at 15 Hz: at least 44 periods
    assert 0 < s["startup_s"] and time.time() - t0 - s["startup_s"] >= 44 / 15
    # each tick starts on its wall-clock schedule, never ahead of it (unpaced ticks would start early)
    j = s["tick_jitter_ms"]
    assert j is not None and -0.5 < j["p50"] <= j["p99"] <= j["max"]
    assert s["deadline_misses"] <= 45 and len(s["missed_ticks"]) == s["deadline_misses"]
    assert all(ep == 0 and 0 <= step < 45 for ep, step in s["missed_ticks"])


def test_realtime_mode_names_the_ticks_whose_command_came_too_late(endpoint, tmp_path):
    faults = tmp_path / "drop.yaml"  # every third command lost: those ticks get no command in time
    faults.write_text('seed: 3\nrules:\n  - {key: "coord/command", drop: 0.34}\n')
    rec = tmp_path / "run.rrd"
    s = run(RunOptions(scenario="human_interference", policy="rule", mode="realtime", max_steps=30,
                       endpoint=endpoint, faults=str(faults), record=str(rec)))
    assert s["steps"] == 30 and 3 <= s["deadline_misses"] == len(s["missed_ticks"])
    assert all(ep == 0 and 0 <= step < 30 for ep, step in s["missed_ticks"])
    assert s["missed_ticks"] == sorted(s["missed_ticks"])
    # each of them executed the plan of the state before (verified over the horizon), not the fallback; only ticks
    # before the first command of all (lost too: the faults' draw follows the run id) have no plan to hold
    executed = load_run(rec).executed
    first = min(t for t in executed if executed[t]["how"] == "fresh")
    assert s["held_ticks"] + s["fallback_steps"] == s["deadline_misses"] and s["fallback_steps"] == first
    assert all(executed[t]["how"] == "fallback" for t in executed if t < first)
    held = sorted(executed[t]["plan_offset"] for t in executed if executed[t]["how"] == "held")
    assert len(held) == s["held_ticks"] and held[0] >= 1
    r = replay(rec)  # what was executed, held steps included, re-drives the world to the same states
    assert r["match"] and r["executed"]["held"] == s["held_ticks"]


def test_realtime_a_late_agent_costs_a_stand_in_not_the_tick(endpoint, tmp_path):
    # agent 1's proposals come 150 ms late, past the tick (67 ms): in real time the coordinator waits for
    # proposals at most 0.4 of the tick, decides with a stand-in for the missing one and the world gets its
    # command in time (a coordinator waiting its full 1 s deadline would miss nearly every tick)
    faults = tmp_path / "late.yaml"
    faults.write_text('seed: 1\nrules:\n  - {key: "agent/1/proposal", delay_ms: 150}\n')
    s = run(RunOptions(scenario="human_interference", policy="rule", mode="realtime", max_steps=45,
                       endpoint=endpoint, faults=str(faults)))
    assert s["steps"] == 45 and s["collision_rate"] == 0.0
    # agent 1's, nearly every tick: its last proposal (2-3 ticks old) reused, a stand-in before the first came
    assert s["stale_proposals"] >= 35 and s["stand_ins"] + s["stale_proposals"] >= 40
    assert s["deadline_misses"] <= 5, s["missed_ticks"]  # a loaded machine may miss a few


def test_realtime_a_late_command_is_decided_where_it_will_apply(endpoint, tmp_path):
    # 40 ms on the state and on the command: each command reaches the world a tick after its state; the coordinator
    # decides on the scene advanced by the commands in flight (agents.tricod.lookahead), and its plan is verified
    # from there on: the world executes it within that horizon, no tick on the fallback after the first plan
    faults = tmp_path / "late.yaml"
    faults.write_text('seed: 1\nrules:\n  - {key: "world/state", delay_ms: 40}\n  - {key: "coord/command", delay_ms: 40}\n')
    rec = tmp_path / "run.rrd"
    s = run(RunOptions(scenario="human_interference", policy="rule", mode="realtime", max_steps=45,
                       endpoint=endpoint, faults=str(faults), record=str(rec)))
    assert s["steps"] == 45 and s["collision_rate"] == 0.0
    assert s["command_lag_max"] >= 1 and s["lookahead_max"] == s["command_lag_max"]
    assert s["lookahead_ticks"] >= 30  # every decision once the world reported the lag
    executed = load_run(rec).executed
    first = min(t for t in executed if executed[t]["how"] != "fallback")
    assert all(executed[t]["how"] == "held" for t in executed if t > first + 2), executed
    assert s["fallback_steps"] == first


def _thread_names(pid: int) -> set[str]:
    names = set()
    try:
        for t in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{t}/comm") as f:
                names.add(f.read().strip())
    except OSError:  # gone meanwhile
        pass
    return names


def test_external_agent_joins_by_hand(endpoint):
    import subprocess
    import sys
    import threading

    procs, seen, done = [], {}, threading.Event()

    def watch(group):  # every process's thread names while the run goes on
        while not done.wait(0.05):
            for name, p in [*group.procs.items(), *(("agent2-by-hand", q) for q in procs)]:
                seen.setdefault(name, set()).update(_thread_names(p.pid))

    def start_external(group, run_id):
        procs.append(subprocess.Popen([sys.executable, "-m", "bench.cli", "agent", "--vehicle", "2", "--connect",
                                       endpoint, "--run-id", run_id, "--policy", "rule"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        threading.Thread(target=watch, args=(group,), daemon=True).start()

    try:
        s = run(RunOptions(scenario="human_interference", policy="rule", external_agents=[2], max_steps=30,
                           endpoint=endpoint), on_started=start_external)
        time.sleep(0.2)
    finally:
        done.set()
        for p in procs:
            p.terminate()
            p.wait(10)
    assert s["steps"] == 30 and s["stand_ins"] == 0 and s["fallbacks"] == 0
    # the agents' Zenoh runs on one thread (node_common.one_zenoh_thread); world, coordinator, router on Zenoh's default
    zenoh_threads = {name: {t for t in names if t[:3] in ("app", "rx-", "tx-", "net", "acc")}
                     for name, names in seen.items()}
    agents = [n for n in zenoh_threads if n.startswith("agent")]
    assert {"agent0", "agent1", "agent2-by-hand"} <= set(agents), zenoh_threads
    assert all("app-0" in zenoh_threads[n] and all(t.startswith("app-") for t in zenoh_threads[n]) for n in agents), \
        zenoh_threads  # (app-1... are the runtime's blocking pool)
    for name in ("router", "world", "coordinator"):
        assert {"rx-0", "tx-0"} <= zenoh_threads[name], zenoh_threads


def test_missing_fault_plan_fails_before_start(endpoint):
    with pytest.raises(ConfigError, match="x.yaml"):
        run(RunOptions(scenario="human_interference", policy="rule", faults="x.yaml", endpoint=endpoint))


def test_spawned_viewer_gets_a_memory_limit(tmp_path, monkeypatch):
    from bench.orchestration import launcher

    started = []
    group = launcher.ProcessGroup(tmp_path)
    monkeypatch.setattr(group, "start", lambda name, cmd: started.append((name, cmd)))
    monkeypatch.setattr(launcher.time, "sleep", lambda s: None)
    launcher._start_viewer(group, "2GB")
    (name, cmd), = started
    assert name == "viewer" and cmd[cmd.index("--memory-limit") + 1] == "2GB"
