import json
import threading

import pytest

from bench.orchestration.launcher import RunOptions, run
from bench.runtime.faults import (
    FaultInjector,
    FaultPlan,
    FaultRule,
    SequenceTracker,
    load_faults,
)
from world.typed_config import ConfigError


def deliver(inj, key, n):
    out = []
    for seq in range(1, n + 1):
        inj.apply(key, f"m{seq}".encode(), out.append, lambda d, p: out.append(p))
    inj.flush(lambda k, p: out.append(p))
    return out


def test_injector_is_seeded_and_counts_every_kind():
    plan = FaultPlan(seed=3, rules=(FaultRule(key="world/obs/*", drop=0.2, duplicate=0.2, reorder=0.2, corrupt=0.1),))
    a = FaultInjector(plan, "r/world/0")
    b = FaultInjector(plan, "r/world/0")
    key = "tricod/r/world/obs/1"
    out_a, out_b = deliver(a, key, 500), deliver(b, key, 500)
    assert out_a == out_b and a.injected() == b.injected()
    c = a.injected()
    assert all(c[k] > 20 for k in ("drop", "duplicate", "reorder", "corrupt"))
    assert len(out_a) == 500 - c["drop"] + c["duplicate"]
    # keys that match no rule are untouched
    assert deliver(FaultInjector(plan, "x"), "tricod/r/coord/command", 50) == [f"m{i}".encode() for i in range(1, 51)]


def test_tracker_counts_exactly():
    t = SequenceTracker()
    for s in (1, 2, 4, 4, 3, 6, 7):  # 5 lost, 4 duplicated, 3 reordered
        t.observe("k", s)
    t.corrupt("k")  # 8 arrived corrupted: its gap is not a drop
    t.observe("k", 9)
    t.end_of_stream("k", 11)  # 10 and 11 lost at the end
    assert t.detected() == {"drop": 3, "duplicate": 1, "reorder": 1, "corrupt": 1}
    t.observe("tricod/run/world/obs/2", 2)  # 1 lost on another key
    assert t.detected_by_key() == {"k": {"drop": 3, "duplicate": 1, "reorder": 1, "corrupt": 1},
                                   "world/obs/2": {"drop": 1}}


def test_end_of_stream_handled_before_the_last_message_is_no_fault():
    # the announcement comes through another subscriber's thread: it can overtake the stream's tail
    t = SequenceTracker()
    t.observe("k", 1)
    t.end_of_stream("k", 3)
    assert t.detected() == {"drop": 2}  # read now, 2 and 3 are missing
    t.observe("k", 2)
    t.observe("k", 3)
    assert t.detected() == {} and t.detected_by_key() == {}
    t.end_of_stream("j", 3)  # before the first message of "j" is handled
    assert t.detected() == {}  # a stream without a message here is not judged
    t.observe("j", 1)
    t.observe("j", 2)
    assert t.detected() == {"drop": 1} and t.detected_by_key() == {"j": {"drop": 1}}


def test_delay_line_keeps_order_and_drains_at_close():
    import time

    from bench.runtime.faults import DelayLine

    got = []
    line = DelayLine(lambda k, p: got.append(p))
    for i in range(300):
        line.put(0.002, "k", i)
    time.sleep(0.3)
    assert got == list(range(300))  # late, in order
    for i in range(300, 310):
        line.put(10.0, "k", i)  # not due before close
    t = time.monotonic()
    line.drain()
    assert got == list(range(310)) and time.monotonic() - t < 2.0  # sent at close, not lost
    line.put(1.0, "k", 310)  # after close: at once
    assert got[-1] == 310


def test_delay_line_message_put_while_draining_does_not_overtake():
    import time

    from bench.runtime.faults import DelayLine

    got, release = [], threading.Event()

    def send(_k, p):
        got.append(p)
        if p == 0:
            release.wait(5.0)  # the drain is stuck sending the first queued message

    line = DelayLine(send)
    for i in range(3):
        line.put(10.0, "k", i)
    drainer = threading.Thread(target=line.drain)
    drainer.start()
    while not got:
        time.sleep(0.001)
    line.put(0.02, "k", 3)  # another thread publishes while the line drains
    release.set()
    drainer.join(5.0)
    assert got == [0, 1, 2, 3]


def test_bad_fault_plans(tmp_path):
    p = tmp_path / "f.yaml"
    p.write_text("rules:\n  - {key: 'world/obs/*', drop: 1.5}\n")
    with pytest.raises(ConfigError, match="drop"):
        load_faults(p)
    p.write_text("rules:\n  - {key: 'world/obs/*', lose: 0.1}\n")
    with pytest.raises(ConfigError, match="lose"):
        load_faults(p)


@pytest.mark.parametrize("plan", ["configs/faults/drop_obs_10.yaml", "configs/faults/mixed.yaml",
                                  "configs/faults/delay_proposals.yaml"])
def test_injected_faults_are_detected_exactly(endpoint, plan):
    s = run(RunOptions(scenario="human_interference", policy="rule", max_steps=40, episodes=2, faults=plan,
                       endpoint=endpoint))
    assert s["steps"] == 80
    assert s["faults_injected"] and s["faults_injected"] == s["faults_detected"]
    # per key and kind, and per episode: errors that cancel out in the totals would show here
    assert s["faults_injected_by_key"] == s["faults_detected_by_key"], s["faults_detected_by_process"]
    eps = s["faults_by_episode"]
    assert set(eps) == {"0", "1"} and all(e["injected"] == e["detected"] for e in eps.values()), eps
    assert s["collision_rate"] == 0.0
    if "delay" in plan:
        assert s["faults_delayed"] > 0 and s["latency_p50_ms"] > 20.0  # every proposal came 20 ms late


def test_faults_attributed_to_their_episode_at_the_boundary():
    # publisher side: counts per episode, key and kind
    plan = FaultPlan(seed=1, rules=(FaultRule(key="world/obs/*", drop=0.3, duplicate=0.2, reorder=0.2),))
    inj = FaultInjector(plan, "r/world/0")
    out = []
    for seq in range(1, 201):
        inj.apply("tricod/r/world/obs/0", f"m{seq}".encode(), out.append, None, episode=seq // 101)
    by_ep = inj.injected_by_episode()
    assert set(by_ep) == {"0", "1"}
    assert sum(n for e in by_ep.values() for n in e["world/obs/0"].values()) == sum(inj.injected().values())
    assert inj.injected_by_key() == {"world/obs/0": inj.injected()}
    # receiver side: 10 (last of episode 0) and 11 (first of episode 1) lost; 12 duplicated; 15 late
    t = SequenceTracker()
    key = "tricod/r/world/obs/0"
    for seq, ep in ((9, 0), (12, 1), (12, 1), (13, 1), (14, 1), (16, 1), (15, 1)):
        t.observe(key, seq, ep)
    t.end_of_stream(key, 17, [[0, 1], [1, 11]])  # 17 lost at the end, and where episode 1 began
    assert t.detected_by_episode() == {"0": {"world/obs/0": {"drop": 9}},  # 1..8 and 10
                                       "1": {"world/obs/0": {"drop": 2, "duplicate": 1, "reorder": 1}}}
    # without the announcement the receiver goes by the first message it saw of each episode
    t2 = SequenceTracker()
    for seq, ep in ((1, 0), (2, 0), (4, 1)):
        t2.observe(key, seq, ep)
    assert t2.detected_by_episode() == {"0": {"world/obs/0": {"drop": 1}}}


def test_restarted_publisher_is_a_new_stream_not_duplicates():
    t = SequenceTracker()
    for seq in (1, 1, 2, 3, 5):  # an injected duplicate of 1 right after it; 4 lost
        t.observe("tricod/r/coord/command", seq, 0)
    for seq in (1, 2, 3):  # a restarted coordinator numbers from 1 again
        assert t.observe("tricod/r/coord/command", seq, 0) == "ok"
    assert t.detected_by_key() == {"coord/command#1": {"drop": 1, "duplicate": 1}}
    t.observe("tricod/r/world/state", 2, 0)
    assert t.observe("tricod/r/world/state", 1, 0) == "reordered"  # a late first message is no restart
    assert t.detected_by_key()["world/state"] == {"reorder": 1}


def _watch(endpoint, run_id, on_state):
    from bench.runtime import protocol as P
    from bench.runtime.bus import Bus

    bus = Bus(endpoint, run_id, "test", "0")
    bus.subscribe(bus.key("world", "state"), P.WorldState, on_state)
    return bus


def test_agent_killed_then_restarted_rejoins(endpoint):
    import subprocess
    import time

    from bench.orchestration.launcher import agent_command
    from bench.runtime.coordinator_node import STALE_TICKS

    # realtime (15 Hz): the 70 ticks between kill and restart take 4.7 s, time for a process to start
    # (in lockstep the world would race through them while the coordinator stands in)
    opts = RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=150, endpoint=endpoint,
                      mode="realtime")
    state, extra = {}, []

    def hook(group, run_id):
        def on_state(msg, _k):
            if msg.step == 30 and "killed" not in state:
                state["killed"], state["dt"] = time.monotonic(), msg.dt
                group.kill("agent1")
            if msg.step == 80 and "restarted" not in state:
                state["restarted"] = time.monotonic()
                cmd = agent_command(1, opts, run_id) + ["--connect", endpoint, "--run-id", run_id]
                extra.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        state["bus"] = _watch(endpoint, run_id, on_state)

    try:
        s = run(opts, on_started=hook)
    finally:
        state["bus"].close()
        for p in extra:
            p.terminate()
            p.wait(10)
    assert s["steps"] == 150 and s["collision_rate"] == 0.0
    assert s["agents_lost"] >= 1 and s["agents_joined"] >= 4  # three at start, agent 1 again
    # stood in while it was away, less the STALE_TICKS its last proposal is held: away is the wall time from kill
    # to restart (this watcher may see tick 30 late on a loaded host, so not simply 50 ticks), plus its start
    away = (state["restarted"] - state["killed"]) / state["dt"]
    assert s["stand_ins"] >= away - STALE_TICKS - 2, (s["stand_ins"], away)
    # and not after it rejoined: without the rejoin the coordinator would stand in for all ~115 ticks after the kill
    assert s["stand_ins"] <= 100, s["stand_ins"]


def test_coordinator_killed_in_accident_scenario_world_falls_back(endpoint):

    state = {}

    def hook(group, run_id):
        def on_state(msg, _k):
            if msg.step == 20 and "killed" not in state:
                state["killed"] = True
                group.kill("coordinator")
        state["bus"] = _watch(endpoint, run_id, on_state)

    try:
        s = run(RunOptions(scenario="traffic_accident", variant="block_left_two", policy="rule", endpoint=endpoint),
                on_started=hook)
    finally:
        state["bus"].close()
    assert state["killed"]
    assert s["fallback_steps"] > 100  # the world drove the platoon itself after the coordinator died
    assert s["collision_rate"] == 0.0


def _stop_then_continue(endpoint, proc, stop_step, cont_step, opts):
    """Run ``opts`` with process ``proc`` frozen (SIGSTOP) from ``stop_step`` to ``cont_step`` (SIGCONT)."""
    import os
    import signal

    state = {}

    def hook(group, run_id):
        pid = group.procs[proc].pid

        def on_state(msg, _k):
            if msg.step == stop_step and "stopped" not in state:
                state["stopped"] = True
                os.kill(pid, signal.SIGSTOP)
            if msg.step == cont_step and "cont" not in state:
                state["cont"] = True
                os.kill(pid, signal.SIGCONT)
        state["bus"] = _watch(endpoint, run_id, on_state)

    try:
        s = run(opts, on_started=hook)
    finally:
        state["bus"].close()
    assert state.get("cont")
    return s


def test_agent_sigstop_then_sigcont(endpoint):
    s = _stop_then_continue(endpoint, "agent2", 30, 45, RunOptions(
        scenario="hil_static_obstruction", policy="rule", max_steps=120, endpoint=endpoint))
    assert s["steps"] == 120 and s["collision_rate"] == 0.0
    assert s["stand_ins"] > 0 and s["fallbacks"] == 0  # the coordinator stood in; the world never had to


def test_router_restart_mid_episode(endpoint):
    state = {}

    def hook(group, run_id):
        def on_state(msg, _k):
            if msg.step == 40 and "go" not in state:
                state["go"] = True
                threading.Thread(target=lambda: state.update(new=group.restart("router", down_s=0.5)),
                                 daemon=True).start()
        state["bus"] = _watch(endpoint, run_id, on_state)

    try:
        s = run(RunOptions(scenario="hil_static_obstruction", policy="rule", max_steps=150, endpoint=endpoint),
                on_started=hook)
    finally:
        state["bus"].close()
    assert "new" in state and state["new"].pid != 0
    assert s["steps"] == 150 and s["collision_rate"] == 0.0  # everybody reconnected and the episode went on


def test_coordinator_sigstop_then_sigcont(endpoint):
    # between steps 30 and 80 (3.3 s, longer than the 2 s lease) the world goes on without the coordinator.
    # In real time: in lockstep the world races through the fallback ticks once the coordinator's lease has
    # expired, and can end the episode before the resumed coordinator's session is back (a CI run did).
    s = _stop_then_continue(endpoint, "coordinator", 30, 80, RunOptions(
        scenario="traffic_accident", variant="block_left_two", policy="rule", max_steps=200, endpoint=endpoint,
        mode="realtime"))
    assert s["steps"] == 200 and s["collision_rate"] == 0.0
    missed = [step for _ep, step in s["missed_ticks"]]
    assert len([t for t in missed if 30 <= t <= 80]) >= 40  # the world drove while the coordinator was frozen ...
    # ... and the coordinator commands again 2 s after SIGCONT: a coordinator that stayed away would miss all 90
    # ticks after 110. A loaded CI machine misses a few in bursts (a run missed 154 and 181-185), so not zero.
    assert len([t for t in missed if t > 110]) <= 20


def test_campaign_pairs_each_episode_with_the_baseline_of_its_seed():
    from bench.experiments.campaign import rows

    def result(case, kind, collisions, inj=None, det=None):
        eps = [{"seed": 7 + i, "collision": c, "steps": 10, "reward": 1.5 - c} for i, c in enumerate(collisions)]
        fe = {str(i): {"injected": inj or {}, "detected": det or {}} for i in range(len(collisions))}
        return {"scenario": "s", "case": case, "kind": kind, "policy": "rule", "seeds": [7, 8],
                "summary": {"per_episode": eps, "faults_by_episode": fe}}

    lost = {"world/obs/1": {"drop": 3}}
    table = rows([result("baseline", "baseline", [True, False]),
                  result("drop obs 30%", "drop", [True, True], lost, lost),
                  result("corrupt 5%", "corrupt", [False, False], lost, {"world/obs/1": {"drop": 2}})])
    by = {(r["case"], r["seed"]): r for r in table}
    assert by[("drop obs 30%", 7)]["caused"] == 0 and by[("drop obs 30%", 7)]["status"] == "pass"
    assert by[("drop obs 30%", 8)]["caused"] == 1 and by[("drop obs 30%", 8)]["status"] == "fail"
    assert by[("corrupt 5%", 7)]["caused"] == -1 and by[("corrupt 5%", 7)]["status"] == "fail"  # 3 injected, 2 found
    assert {r["baseline_collisions"] for r in table if r["seed"] == 7} == {1}
    assert by[("drop obs 30%", 7)]["identical_to_baseline"] and not by[("drop obs 30%", 8)]["identical_to_baseline"]


def test_campaign_runs_full_episodes_against_the_baseline():
    from bench.experiments.campaign import campaign, rows

    res = campaign(("human_interference",), (0, 1), workers=2, base_port=18700, only=("drop obs 30%", "world kill"))
    assert [r["case"] for r in res] == ["baseline", "drop obs 30%", "world kill"]
    table = rows(res)
    drop = [r for r in table if r["case"] == "drop obs 30%"]
    assert [r["seed"] for r in drop] == [0, 1] and all(r["steps"] == 451 for r in drop)  # full episodes
    assert all(r["baseline_collisions"] is not None and r["injected"] == r["detected"] for r in drop)
    assert all(sum(r["injected"]["world/obs/1"].values()) > 50 for r in drop)
    by_process = res[1]["summary"]["faults_detected_by_process"]  # kept: it names the receiver of a loss
    assert {"agent0", "agent1", "agent2"} <= set(by_process) and "world/obs/1" in by_process["agent1"], by_process
    kill = next(r for r in table if r["case"] == "world kill")
    assert kill["status"] == "pass" and kill["detected_after_s"] <= 2.0, kill


def test_a_stopped_campaign_resumes_from_its_finished_cases(tmp_path):
    # cases finished before a stop (cases.jsonl) are not run again; one of other seeds is not taken for them
    from bench.experiments.campaign import PROGRESS, campaign, finished_cases

    def done(case, seeds, mark):
        return {"scenario": "human_interference", "case": case, "kind": "x", "seeds": seeds, "policy": "rule",
                "mark": mark}
    (tmp_path / PROGRESS).write_text("".join(json.dumps(r) + "\n" for r in (
        done("baseline", [0, 1], "kept"), done("drop obs 30%", [0, 1], "kept"), done("world kill", [5], "other"))))
    res = campaign(("human_interference",), (0, 1), workers=1, base_port=18760, only=("drop obs 30%", "world kill"),
                   out=tmp_path)
    assert [r["case"] for r in res] == ["baseline", "drop obs 30%", "world kill"]
    assert [r.get("mark") for r in res] == ["kept", "kept", None]
    kill = res[2]
    assert kill["seeds"] == [0, 1] and "world" in kill["error"], kill  # run now: the world was killed, and named
    assert [r["case"] for r in finished_cases(tmp_path)] == ["baseline", "drop obs 30%", "world kill", "world kill"]


def test_late_messages_of_past_ticks_change_nothing(endpoint, tmp_path):
    # reordered states and observations arrive after the tick they belong to: receivers must drop them,
    # not decide (coordinator) or propose (agent) for a tick the world is past
    plan = tmp_path / "reorder.yaml"
    plan.write_text("seed: 3\nrules:\n  - {key: 'world/state', reorder: 0.2}\n  - {key: 'world/obs/*', reorder: 0.2}\n")
    common = dict(scenario="human_interference", policy="rule", max_steps=120, endpoint=endpoint, retransmit=0.03)
    clean = run(RunOptions(**common))
    late = run(RunOptions(**common, faults=str(plan)))
    assert late["faults_injected_by_key"]["world/state"]["reorder"] > 10
    assert late["faults_injected_by_key"] == late["faults_detected_by_key"]
    assert late["stand_ins"] == 0
    assert late["per_episode"][0]["reward"] == clean["per_episode"][0]["reward"]  # the same trajectory
