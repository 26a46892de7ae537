"""``bench compare``: the paper's DRL comparison table (reward, average speed, average headway).

TriCoD runs the full framework in-process (shared actor per CAV + FSM/LQR + twin-world
projection); the baselines run their centralized policy on the joint action, no projection.
Every policy sees the same scenarios and seeds.
"""

from __future__ import annotations

import numpy as np

from agents.checkpoints import load_model, shipped
from agents.policies import make_model_policy, play_episodes
from bench.runtime.inprocess import run_inprocess
from world.env import PlatoonEnv
from world.scenario_config import PAPER_SCENARIOS

SCENARIOS = PAPER_SCENARIOS
PAPER = {  # Table "Performance metrics comparison between proposed method and benchmarks"
    "human_interference": {"a2c": (18.93, 22.23, 10.00), "dqn": (9.47, 25.18, 20.06), "ppo": (22.10, 23.83, 13.85),
                           "rppo": (17.43, 17.57, 9.73), "tricod": (23.07, 20.57, 9.93)},
    "traffic_accident": {"a2c": (6.04, 20.34, 10.50), "dqn": (2.31, 27.72, 9.81), "ppo": (15.05, 20.75, 14.37),
                         "rppo": (4.10, 25.70, 17.10), "tricod": (31.66, 20.59, 11.33)},
    "flow_oscillation": {"a2c": (4.87, 20.18, 10.00), "dqn": (11.83, 20.71, 12.18), "ppo": (58.21, 20.13, 10.00),
                         "rppo": (34.19, 20.15, 9.46), "tricod": (61.07, 20.93, 8.95)},
}


def eval_baseline(algo: str, scenario: str, episodes: int, seed: int, duration: float) -> dict | None:
    path = shipped(algo, scenario)
    if not path.is_file():
        return None
    env = PlatoonEnv(scenario=scenario, overrides={"duration": duration})
    model = load_model(path, algo, env=env)
    return _agg(play_episodes(env, make_model_policy(algo, model), range(seed, seed + episodes)))


def eval_tricod(scenario: str, episodes: int, seed: int, duration: float) -> dict | None:
    if not shipped("tricod", scenario).is_file():
        return None
    r = run_inprocess(scenario, seed=seed, episodes=episodes, policy="tricod",
                      max_steps=int(round(duration * 15)))
    return _agg(r["per_episode"])


def _agg(eps):
    return {"reward": float(np.mean([e["reward"] for e in eps])),
            "reward_std": float(np.std([e["reward"] for e in eps])),
            "avg_speed": float(np.nanmean([e["avg_speed"] for e in eps])),
            "avg_headway": float(np.nanmean([e["avg_headway"] for e in eps])),
            "collision_rate": float(np.mean([e["collision"] for e in eps])), "episodes": len(eps)}


def compare(episodes: int = 10, seed: int = 1000, duration: float = 20.0, algos=("tricod", "a2c", "dqn", "ppo", "rppo"),
            scenarios=SCENARIOS) -> list[dict]:
    rows = []
    for sc in scenarios:
        for algo in algos:
            res = eval_tricod(sc, episodes, seed, duration) if algo == "tricod" else \
                eval_baseline(algo, sc, episodes, seed, duration)
            paper = PAPER.get(sc, {}).get(algo)
            rows.append({"scenario": sc, "algo": algo, "ours": res,
                         "paper": dict(zip(("reward", "avg_speed", "avg_headway"), paper)) if paper else None})
    return rows


def to_markdown(rows, episodes, seed, duration) -> str:
    lines = ["| scenario | model | reward (ours) | speed m/s (ours) | HWD m (ours) | collision rate (ours) | "
             "reward (paper) | speed (paper) | HWD (paper) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        o, p = r["ours"], r["paper"] or {}
        if o is None:
            ours = "not trained | - | - | -"
        else:
            ours = (f"{o['reward']:.2f} +- {o['reward_std']:.2f} | {o['avg_speed']:.2f} | {o['avg_headway']:.2f} | "
                    f"{o['collision_rate']:.2f}")
        paper = " | ".join(f"{p[k]:.2f}" if k in p else "-" for k in ("reward", "avg_speed", "avg_headway"))
        lines.append(f"| {r['scenario']} | {r['algo']} | {ours} | {paper} |")
    lines.append("")
    lines.append(f"{episodes} episodes per cell, seeds {seed}..{seed + episodes - 1}, {duration:.0f} s episodes "
                 "(the training length); our rewards are per-step sums of our R_global and not on the paper's scale.")
    return "\n".join(lines)


def main(args) -> int:
    import json

    rows = compare(args.episodes, args.seed, args.duration)
    md = to_markdown(rows, args.episodes, args.seed, args.duration)
    if args.out:
        from pathlib import Path

        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(md + "\n")
    print(json.dumps(rows) if args.json else md)
    return 0
