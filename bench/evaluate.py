"""``bench eval``: the paper's performance table (and its cross-density table) for any set of policies.

Policies: ``tricod`` (the whole framework in-process: shared actor per CAV, FSM/LQR, priority
projection), a DRL baseline among the shipped ones (``ppo``, ``a2c``, ``dqn``, ``rppo``:
centralized joint action, no projection), ``suplc``, ``siplc`` (model-based, see
``agents.platoon_lc``), ``rule``.  Episodes run in parallel worker processes; every
episode is seeded, so a table is reproducible to the last digit.
"""

from __future__ import annotations

import csv
import json
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

SCENARIOS = ("human_interference", "traffic_accident", "flow_oscillation")
METRICS = ("avg_speed", "avg_headway", "min_ttc", "max_drac", "collision", "passed", "reward")
PAPER = {  # Table "Performance metrics comparison of multiple metrics ..." (speed, HWD, TTC, DRAC, coll., pass)
    "human_interference": {"suplc": (22.58, 9.68, 0.00, 6.00, 1.00, 0.00), "siplc": (22.58, 9.68, 0.00, 6.00, 1.00, 0.00),
                           "drl": (20.46, 10.00, 5.80, 0.25, 0.00, 1.00), "tricod": (20.57, 9.93, 7.15, 0.13, 0.00, 1.00)},
    "traffic_accident": {"suplc": (21.96, 10.18, 2.75, 0.51, 0.52, 0.29), "siplc": (20.81, 10.15, 4.69, 0.23, 0.54, 0.21),
                         "drl": (21.13, 14.10, 1.50, 0.90, 0.19, 0.91), "tricod": (20.59, 11.33, 1.58, 0.82, 0.00, 1.00)},
    "flow_oscillation": {"suplc": (20.28, 10.13, 1.47, 1.05, 0.03, 0.96), "siplc": (19.68, 10.15, 1.73, 0.93, 0.03, 0.97),
                         "drl": (20.93, 10.08, 2.60, 1.40, 0.09, 0.91), "tricod": (20.93, 8.95, 3.19, 0.44, 0.00, 1.00)},
}
DRL = ("ppo", "a2c", "dqn", "rppo")


def run_episodes(policy: str, scenario: str, seeds: list[int], density=None, checkpoint=None) -> list[dict]:
    """Episode metrics of ``policy`` on ``scenario`` for each seed (one process, in order)."""
    import torch

    torch.set_num_threads(1)
    if policy in ("tricod", "rule"):
        from bench.inprocess import run_inprocess

        return [run_inprocess(scenario, seed=s, policy=policy, density=density, checkpoint=checkpoint)
                ["per_episode"][0] for s in seeds]
    from world.env import PlatoonEnv

    env = PlatoonEnv(scenario=scenario, density=density)
    if policy in DRL:
        from agents.checkpoints import load_model, resolve_checkpoint
        from agents.policies import make_model_policy, play_episodes

        path = resolve_checkpoint(checkpoint, scenario, algo=policy)
        return play_episodes(env, make_model_policy(policy, load_model(path, policy, env=env)), seeds)
    from agents.platoon_lc import SiPLC, SuPLC
    from world.twin import TwinScene

    planner = {"suplc": SuPLC, "siplc": SiPLC}[policy]()
    out = []
    for s in seeds:
        env.reset(seed=s)
        planner.reset()
        total, step, done = 0.0, 0, False
        while not done:
            _, r, term, trunc, info = env.step_commands(planner.decide(TwinScene.from_env(env), step))
            total += r
            step += 1
            done = term or trunc
        m = dict(info["episode_metrics"])
        m["reward"] = total
        out.append(m)
    return out


def _task(args):
    policy, scenario, seeds, density, checkpoint = args
    return policy, scenario, seeds, run_episodes(policy, scenario, seeds, density, checkpoint)


def summarize(eps: list[dict]) -> dict:
    out = {"episodes": len(eps)}
    for k in METRICS:
        v = np.array([float(e[k]) for e in eps], dtype=float)
        v = v[np.isfinite(v)]
        out[k] = float(v.mean()) if v.size else None
        out[k + "_ci95"] = float(1.96 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0
    return out


def evaluate(policies, scenarios, episodes: int, seed: int = 0, workers: int | None = None, density=None,
             progress: bool = True) -> dict:
    """{scenario: {policy: summary}} with per-episode results under ``"episodes"``."""
    from tqdm import tqdm

    seeds = list(range(seed, seed + episodes))
    workers = workers or os.cpu_count() or 2
    chunk = max(1, int(np.ceil(episodes / workers)))
    tasks = [(p, sc, seeds[i:i + chunk], density, None) for sc in scenarios for p in policies
             for i in range(0, len(seeds), chunk)]
    results: dict = {sc: {p: {} for p in policies} for sc in scenarios}
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as ex, \
            tqdm(total=len(tasks) * chunk, desc="eval", unit="episode", disable=not progress) as bar:
        for f in as_completed([ex.submit(_task, t) for t in tasks]):
            p, sc, ss, eps = f.result()
            for s, e in zip(ss, eps):
                results[sc][p][s] = e
            bar.update(len(ss))
    table = {}
    for sc in scenarios:
        table[sc] = {}
        for p in policies:
            eps = [results[sc][p][s] for s in seeds]
            table[sc][p] = summarize(eps) | {"per_episode": eps}
    return table


def to_markdown(table: dict, command: str) -> str:
    lines = [f"# Evaluation\n\nMade with `{command}`; mean +- 95 % confidence half-width over episodes; "
             "the paper's value in brackets.\n",
             "| scenario | model | avg speed m/s | avg HWD m | min TTC s | max DRAC m/s^2 | collision rate | pass rate |",
             "|---|---|---|---|---|---|---|---|"]
    for sc, rows in table.items():
        for p, s in rows.items():
            paper = PAPER.get(sc, {}).get("drl" if p in DRL else p)
            cells = []
            for i, k in enumerate(("avg_speed", "avg_headway", "min_ttc", "max_drac", "collision", "passed")):
                v = s[k]
                txt = "-" if v is None else f"{v:.2f} +- {s[k + '_ci95']:.2f}"
                if paper:
                    txt += f" [{paper[i]:.2f}]"
                cells.append(txt)
            lines.append(f"| {sc} | {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(table: dict, path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scenario", "policy", "seed"] + list(METRICS))
        for sc, rows in table.items():
            for p, s in rows.items():
                for e in s["per_episode"]:
                    w.writerow([sc, p, e.get("seed", "")] + [e[k] for k in METRICS])


def main(args) -> int:
    scenarios = SCENARIOS if args.scenarios == "all" else tuple(args.scenarios.split(","))
    policies = tuple(args.policies.split(","))
    if args.cross_density:
        print("bench eval --cross-density: needs TriCoD and the DRL baseline trained at each density level "
              "(agents/trained/<algo>_<scenario>_<level>.zip); only the default (medium) policies are shipped",
              flush=True)
        return 2
    table = evaluate(policies, scenarios, args.episodes, args.seed, args.workers)
    cmd = (f"bench eval --scenarios {args.scenarios} --policies {args.policies} --episodes {args.episodes} "
           f"--seed {args.seed}")
    md = to_markdown(table, cmd)
    print(md)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "eval.md").write_text(md + "\n")
        write_csv(table, out / "eval.csv")
        (out / "eval.json").write_text(json.dumps(
            {sc: {p: {k: v for k, v in s.items() if k != "per_episode"} for p, s in r.items()}
             for sc, r in table.items()}, indent=1))
    return 0
