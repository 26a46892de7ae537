"""Benchmarks: ``bench perf loop | twin | train`` (``perf world`` lives in ``bench.perf.world``).

Each prints its figure next to a baseline measured in the same run.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time

import numpy as np

from agents.checkpoints import resolve_checkpoint
from agents.train_config import load_train_config
from bench.orchestration.launcher import RunOptions, run
from bench.orchestration.process_plan import module
from bench.perf.world import scene_env
from bench.runtime.agent_node import AgentLogic
from bench.runtime.bus import open_session, session_config
from bench.runtime.coordinator_node import make_decider
from agents.tricod.decision import AgentProposal
from bench.runtime.node_common import one_zenoh_thread
from world.actions import CRUISE, HIGHWAY_ACTION, SHIELD_ACTIONS, all_joint_actions
from world.env import PlatoonEnv
from agents.tricod.projection import project_exhaustive, project_priority
from world.stock import stock_env_like
from agents.tricod.twin import TwinScene
from world.shield import DEFAULT_SHIELD

PY = sys.executable


# ---------------------------------------------------------------- perf loop
def _echo_main(argv) -> int:
    """A process that answers every ping with a pong (the raw round-trip floor)."""
    import zenoh

    endpoint, ping, pong, links = argv
    one_zenoh_thread()  # as an agent
    s = open_session(session_config(endpoint, links))
    pub = s.declare_publisher(pong, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    s.declare_subscriber(ping, lambda sample: pub.put(sample.payload.to_bytes()))
    tok = s.liveliness().declare_token(pong + "/alive")
    try:
        while True:
            time.sleep(1)
    finally:
        tok.undeclare()
        s.close()


def raw_rtt(endpoint: str, n: int = 1000, links: str = "direct") -> np.ndarray:
    """Round trips [ms] of 200 B between this process and an echo process that joined the same router, with
    the run's links (direct: peer to peer; routed: through the router); the echo's Zenoh on one thread, as an
    agent's."""
    import zenoh

    router = subprocess.Popen([*module(PY, "bench.runtime.router"), "--listen", endpoint], stderr=subprocess.DEVNULL)
    echo = None
    try:
        time.sleep(1.0)
        echo = subprocess.Popen([*module(PY, "bench.perf.suite"), "echo", endpoint, "perf/ping", "perf/pong", links])
        s = open_session(session_config(endpoint, links))
        got = threading.Event()
        s.declare_subscriber("perf/pong", lambda sample: got.set())
        pub = s.declare_publisher("perf/ping", congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        payload = b"x" * 200
        t0 = time.time()
        while True:  # wait for the echo to be connected
            got.clear()
            pub.put(payload)
            if got.wait(0.2) or time.time() - t0 > 20:
                break
        out = []
        for _ in range(n):
            got.clear()
            t = time.perf_counter()
            pub.put(payload)
            got.wait(2.0)
            out.append((time.perf_counter() - t) * 1e3)
        s.close()
        return np.array(out)
    finally:
        for p in (echo, router):
            if p is not None:
                p.terminate()
                p.wait(5)


def perf_loop(ticks: int = 1000, endpoint: str = "tcp/127.0.0.1:17999", projection: str = "identity",
              n_cavs: int = 3, links: str = "direct", seed: int = 0, rt_priority: int = 0) -> dict:
    """State published -> command received over ``ticks`` lockstep ticks (rule policy, the DRL path every
    tick: no FSM), where the time goes per stage, and the raw Zenoh round trip measured in the same run."""

    episodes = 3
    opts = RunOptions(scenario="human_interference", variant="aggressive_crowd", policy="rule",
                      projection=projection, fsm=False, episodes=episodes, max_steps=math.ceil(ticks / episodes),
                      endpoint=endpoint, n_cavs=n_cavs, links=links, seed=seed, rt_priority=rt_priority)
    s = run(opts)
    lat = np.array(s["latency_ms"], dtype=float)
    rtt = raw_rtt(endpoint.rsplit(":", 1)[0] + ":" + str(int(endpoint.rsplit(":", 1)[1]) + 1), links=links)
    return {"ticks": int(lat.size), "projection": projection, "n_cavs": n_cavs, "links": links, "seed": seed,
            "rt_priority": rt_priority, "stages": s["stage_ms"], "cpu_ms_per_tick": s["cpu_ms_per_tick"],
            "p50_ms": round(float(np.percentile(lat, 50)), 3),
            "p99_ms": round(float(np.percentile(lat, 99)), 3), "max_ms": round(float(lat.max()), 3),
            "raw_rtt_p50_ms": round(float(np.percentile(rtt, 50)), 3),
            "raw_rtt_p99_ms": round(float(np.percentile(rtt, 99)), 3),
            "overhead_p50_ms": round(float(np.percentile(lat, 50) - np.percentile(rtt, 50)), 3)}


def format_loop(r: dict) -> str:
    stages = "".join(f"\n    {k:<17} p50 {v['p50']:7.3f} ms  p99 {v['p99']:7.3f} ms" for k, v in r["stages"].items())
    return (f"decision loop, lockstep, {r['n_cavs']} CAVs, {r['projection']} projection, {r['links']} links, "
            f"{r['ticks']} ticks from seed {r['seed']}"
            + (f", SCHED_RR priority {r['rt_priority']}" if r["rt_priority"] else "") + "\n"
            f"  state published -> command received: p50 {r['p50_ms']:.2f} ms  p99 {r['p99_ms']:.2f} ms  "
            f"max {r['max_ms']:.2f} ms\n"
            f"  raw Zenoh round trip (200 B, same links):  p50 {r['raw_rtt_p50_ms']:.3f} ms  "
            f"p99 {r['raw_rtt_p99_ms']:.3f} ms\n"
            f"  overhead above the raw round trip (p50): {r['overhead_p50_ms']:.2f} ms\n"
            f"  stages (agents = state sent -> last proposal sent; coordinator = proposals in -> command out):"
            + stages + "\n  CPU per tick (every thread; the world's includes its highway-env step): "
            + ", ".join(f"{k} {v:.2f} ms" for k, v in (r["cpu_ms_per_tick"] or {}).items()))


# ---------------------------------------------------------------- perf twin
def perf_twin(vehicles=(20, 40, 60), horizons=(15, 30), reps: int = 20, baseline_candidates: int = 3) -> list[dict]:
    """Twin-world projection time vs deepcopy-and-step of stock highway-env, same scene."""
    import copy

    rows = []
    for nv in vehicles:
        env = scene_env(nv - 3)
        for _ in range(15):
            env.step([CRUISE] * 3)
        scene = TwinScene.from_env(env)
        probs = np.tile([0.1, 0.1, 0.1, 0.1, 0.6], (3, 1))
        stock = stock_env_like(env)
        table = all_joint_actions(3)
        for hz in horizons:
            project_priority(scene, probs, hz, shield=DEFAULT_SHIELD)  # warm (numba)
            project_exhaustive(scene, probs, hz, shield=DEFAULT_SHIELD)
            for mode in ("priority", "exhaustive"):
                fn = (lambda: project_priority(scene, probs, hz, shield=DEFAULT_SHIELD)) if mode == "priority" else \
                    (lambda: project_exhaustive(scene, probs, hz, shield=DEFAULT_SHIELD))
                t = time.perf_counter()
                for _ in range(reps):
                    res = fn()
                ms = (time.perf_counter() - t) / reps * 1e3
                # baseline: deepcopy the stock road and step it hz steps per candidate (no observations)
                n_cand = res.candidates
                t = time.perf_counter()
                for c in range(baseline_candidates):
                    road = copy.deepcopy(stock.road)
                    acts = table[c * 7 % len(table)]
                    for v, a in zip(road.vehicles[:3], acts):
                        v.act(HIGHWAY_ACTION[a])
                    for _ in range(hz):
                        road.act()
                        road.step(1 / 15)
                per_cand = (time.perf_counter() - t) / baseline_candidates * 1e3
                base = per_cand * n_cand
                rows.append({"vehicles": len(env.road.vehicles) + len(env.road.objects), "horizon": hz,
                             "mode": mode, "candidates": n_cand, "ms": round(ms, 3), "baseline_ms": round(base, 1),
                             "ratio": round(base / ms, 1)})
    return rows


def perf_twin_scaling(ns=(3, 4, 6, 8, 10), reps: int = 10) -> list[dict]:

    out = []
    for n in ns:
        env = scene_env(37, n_cavs=n)
        for _ in range(10):
            env.step([CRUISE] * n)
        scene = TwinScene.from_env(env)
        probs = np.tile([0.1, 0.1, 0.1, 0.1, 0.6], (n, 1))
        project_priority(scene, probs, 15, shield=DEFAULT_SHIELD)
        t = time.perf_counter()
        for _ in range(reps):
            res = project_priority(scene, probs, 15, shield=DEFAULT_SHIELD)
        out.append({"n_cavs": n, "ms": round((time.perf_counter() - t) / reps * 1e3, 3),
                    "candidates": res.candidates, "joint_space": SHIELD_ACTIONS ** n})
    return out


def format_twin(rows, scaling) -> str:
    lines = ["twin-world projection (ours) vs deepcopy-and-step of the stock highway-env road per candidate "
             "(measured on 3 candidates, times the count), same scene, same run",
             f"{'vehicles':>8} {'T_n':>4} {'mode':>10} {'cands':>6} {'ours ms':>9} {'baseline ms':>12} {'ratio':>8}"]
    for r in rows:
        lines.append(f"{r['vehicles']:>8} {r['horizon']:>4} {r['mode']:>10} {r['candidates']:>6} {r['ms']:>9.2f} "
                     f"{r['baseline_ms']:>12.1f} {r['ratio']:>7.0f}x")
    if scaling:
        lines.append("priority mode scaling with N CAVs (40 vehicles, T_n = 15):")
    for s in scaling:
        lines.append(f"  N={s['n_cavs']:>2}: {s['ms']:.2f} ms, {s['candidates']} candidates (6^N = {s['joint_space']})")
    return "\n".join(lines)


# -------------------------------------------------------------- perf decide
def perf_decide(scenario: str = "traffic_accident", n_cavs: int = 10, density: str = "hard", steps: int = 300,
                seed: int = 0) -> dict:
    """The coordinator's decision over one in-process episode driven by it (shipped TriCoD proposals, FSM on,
    as ``bench run``), and on the same scenes the priority projection of the proposals with the compiled
    search against the readable one (``lazy=False``, every option simulated), same run."""
    env = PlatoonEnv(scenario=scenario, density=density, n_cavs=n_cavs)
    ckpt = str(resolve_checkpoint(None, scenario))
    agents = [AgentLogic(v, "tricod", seed, ckpt) for v in range(env.n_cavs)]
    decider = make_decider(env.n_cavs, "priority", 15, seed, True, shield=DEFAULT_SHIELD)
    obs, _ = env.reset(seed=seed)
    t = {"decide": [], "compiled": [], "readable": []}
    for step in range(steps):
        props = {v: AgentProposal.of(a.propose(0, step, np.asarray(obs[v], dtype=np.float32)))
                 for v, a in enumerate(agents)}
        probs = np.array([p.probs for p in props.values()])
        for name, lazy in (("compiled", True), ("readable", False)):
            scene = TwinScene.from_env(env)  # a new scene each: both pay for its preparation
            t0 = time.perf_counter()
            project_priority(scene, probs, 15, rng=np.random.default_rng(step), lazy=lazy, shield=DEFAULT_SHIELD)
            t[name].append((time.perf_counter() - t0) * 1e3)
        scene = TwinScene.from_env(env)
        t0 = time.perf_counter()
        d = decider.decide(scene, props, 0, step)
        t["decide"].append((time.perf_counter() - t0) * 1e3)
        obs, _, term, trunc, _ = env.step_commands(d.commands)
        if term or trunc:
            break
    out = {"scenario": scenario, "n_cavs": env.n_cavs, "density": density, "ticks": len(t["decide"])}
    for k, v in t.items():
        out[f"{k}_p50_ms"], out[f"{k}_p99_ms"] = (round(float(np.percentile(v, q)), 3) for q in (50, 99))
    out["ratio_mean"] = round(float(np.mean(t["readable"]) / np.mean(t["compiled"])), 1)
    return out


def format_decide(r: dict) -> str:
    return (f"coordinator decision, {r['scenario']} ({r['density']}), {r['n_cavs']} CAVs, TriCoD proposals, "
            f"{r['ticks']} ticks\n"
            f"  Decider.decide (FSM, reformation, projection, LQR check): p50 {r['decide_p50_ms']:.2f} ms  "
            f"p99 {r['decide_p99_ms']:.2f} ms\n"
            f"  priority projection of the proposals, compiled search: p50 {r['compiled_p50_ms']:.2f} ms  "
            f"p99 {r['compiled_p99_ms']:.2f} ms\n"
            f"  ... readable search (every option simulated), same scenes: p50 {r['readable_p50_ms']:.2f} ms  "
            f"p99 {r['readable_p99_ms']:.2f} ms  ({r['ratio_mean']}x the compiled one's mean)")


# --------------------------------------------------------------- perf train
def perf_train(steps: int = 2048, n_envs: int | None = None) -> dict:
    import torch

    from agents.ctde import (
        make_tricod_model,  # lazy: torch and stable-baselines3, only perf train needs them
    )
    from agents.ctde_vec import make_vec_env  # lazy: as above

    torch.set_num_threads(1)
    cfg = load_train_config(n_envs=n_envs)
    vec = make_vec_env("traffic_accident", None, 0, cfg)
    model = make_tricod_model(vec, cfg, 0)
    model.learn(cfg.n_steps * vec.num_envs)  # warm-up (numba compile, first update)
    t = time.perf_counter()
    model.learn(steps * vec.n_cavs, reset_num_timesteps=False)
    sec = time.perf_counter() - t
    vec.close()
    return {"algo": "tricod", "steps": steps, "seconds": round(sec, 2), "steps_per_s": round(steps / sec, 1),
            "minutes_per_1e5": round(1e5 / (steps / sec) / 60, 1), "n_envs": cfg.n_envs}


def _ints(text: str, option: str) -> list[int]:
    try:
        vals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"bench perf: {option} takes comma-separated integers, got {text!r}")
    if not vals or min(vals) <= 0:
        raise SystemExit(f"bench perf: {option} needs positive integers, got {text!r}")
    return vals


def main(args) -> int:
    if args.what == "loop":
        r = perf_loop(args.ticks, projection=args.projection, n_cavs=args.n_cavs or 3, links=args.links,
                      seed=args.seed, rt_priority=args.rt_priority)
        print(json.dumps(r) if args.json else format_loop(r))
    elif args.what == "twin":
        rows = perf_twin(_ints(args.vehicles, "--vehicles"), _ints(args.horizons, "--horizons"), reps=args.reps)
        scaling = [] if args.no_scaling else perf_twin_scaling()
        print(json.dumps(rows) if args.json else format_twin(rows, scaling))
    elif args.what == "decide":
        r = perf_decide(n_cavs=args.n_cavs or 10, steps=args.steps)
        print(json.dumps(r) if args.json else format_decide(r))
    elif args.what == "train":
        r = perf_train(args.train_steps)
        print(json.dumps(r) if args.json else
              f"TriCoD training (mask on): {r['steps_per_s']} env steps/s; 1e5 steps in {r['minutes_per_1e5']} min")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "echo":
        sys.exit(_echo_main(sys.argv[2:]))
