"""``bench eval``: the paper's performance table (and its cross-density table) for any set of policies.

Policies: ``tricod`` (the whole framework in-process: shared actor per CAV, FSM/LQR, priority
projection), a DRL baseline among the shipped ones (``ppo``, ``a2c``, ``dqn``, ``rppo``:
centralized joint action, no projection), ``suplc``, ``siplc`` (model-based, see
``agents.platoon_lc``), ``rule``.  Episodes run in parallel worker processes; every
episode is seeded, so a table is reproducible to the last digit.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from agents.plugins import names_plugin
from world.scenario_config import PAPER_SCENARIOS

SCENARIOS = PAPER_SCENARIOS
METRICS = ("avg_speed", "traffic_ahead_speed", "lane_flow_bound", "avg_headway", "leader_gap", "cohesion", "s1_share", "min_ttc",
           "max_drac", "min_pet", "rss_violation_share", "collision", "collision_at_fault", "passed", "cleared",
           "reward")  # s1_share: only where an FSM decides (tricod, rule)
TABLE = ("avg_speed", "lane_flow_bound", "avg_headway", "leader_gap", "cohesion", "s1_share", "min_ttc", "max_drac", "collision",
         "collision_at_fault", "passed", "cleared")
PAPER_COLUMNS = ("avg_speed", "avg_headway", "min_ttc", "max_drac", "collision", "passed")  # order of PAPER
PAPER = {  # Table "Performance metrics comparison of multiple metrics ..." (speed, HWD, TTC, DRAC, coll., pass)
    "human_interference": {"suplc": (22.58, 9.68, 0.00, 6.00, 1.00, 0.00), "siplc": (22.58, 9.68, 0.00, 6.00, 1.00, 0.00),
                           "drl": (20.46, 10.00, 5.80, 0.25, 0.00, 1.00), "tricod": (20.57, 9.93, 7.15, 0.13, 0.00, 1.00)},
    "traffic_accident": {"suplc": (21.96, 10.18, 2.75, 0.51, 0.52, 0.29), "siplc": (20.81, 10.15, 4.69, 0.23, 0.54, 0.21),
                         "drl": (21.13, 14.10, 1.50, 0.90, 0.19, 0.91), "tricod": (20.59, 11.33, 1.58, 0.82, 0.00, 1.00)},
    "flow_oscillation": {"suplc": (20.28, 10.13, 1.47, 1.05, 0.03, 0.96), "siplc": (19.68, 10.15, 1.73, 0.93, 0.03, 0.97),
                         "drl": (20.93, 10.08, 2.60, 1.40, 0.09, 0.91), "tricod": (20.93, 8.95, 3.19, 0.44, 0.00, 1.00)},
}
DRL = ("ppo", "a2c", "dqn", "rppo")


def run_episodes(policy: str, scenario: str, seeds: list[int], density=None, checkpoint=None,
                 shield: dict | None = None) -> list[dict]:
    """Episode metrics of ``policy`` on ``scenario`` for each seed (one process, in order), each with its ``seed``.
    ``shield``: ``run_inprocess`` options of the decision pipeline (``projection``, ``shield`` config)."""
    eps = _episodes(policy, scenario, seeds, density, checkpoint, shield or {})
    return [m | {"seed": int(s)} for s, m in zip(seeds, eps)]


def _episodes(policy: str, scenario: str, seeds: list[int], density, checkpoint, shield: dict, variant=None,
              overrides=None, traces: list | None = None) -> list[dict]:
    """Each seed's episode metrics; ``traces``: a list that gets each episode's trace (``world.metrics.Trace``)."""
    import torch

    torch.set_num_threads(1)
    if policy in ("tricod", "rule") or names_plugin(policy):  # the framework, the agents' policy inside
        from bench.runtime.inprocess import (
            run_inprocess,  # lazy: each policy kind imports what it runs
        )

        out = []
        for s in seeds:
            r = run_inprocess(scenario, seed=s, policy=policy, density=density, checkpoint=checkpoint, variant=variant,
                              overrides=overrides, keep_trace=traces is not None, **shield)
            out.append(r["per_episode"][0])
            if traces is not None:
                traces.append(r["traces"][0])
        return out
    from world.env import (
        PlatoonEnv,  # lazy: highway-env: only for the DRL baselines and planners
    )

    env = PlatoonEnv(scenario=scenario, density=density, variant=variant, overrides=overrides)
    if policy in DRL:
        from agents.checkpoints import (  # lazy: torch, stable-baselines3
            load_model,
            resolve_checkpoint,
        )
        from agents.policies import (  # lazy: with the checkpoints (torch)
            make_model_policy,
            play_episodes,
        )

        path = resolve_checkpoint(checkpoint, scenario, algo=policy)
        return play_episodes(env, make_model_policy(policy, load_model(path, policy, env=env)), seeds, traces)
    from agents.platoon_lc import SiPLC, SuPLC  # lazy: only for the planners
    from agents.tricod.twin import TwinScene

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
        if traces is not None:
            traces.append(env.trace())
    return out


def _task(args):
    key, policy, scenario, seeds, density, checkpoint, shield = args
    return key, seeds, run_episodes(policy, scenario, seeds, density, checkpoint, shield)


def run_parallel(cells: dict, seeds: list[int], workers: int | None = None, progress: bool = True,
                 desc: str = "eval", shield: dict | None = None, executor: str = "process",
                 address: str | None = None) -> dict:
    """Episodes of every cell {key: (policy, scenario, density, checkpoint)} on ``seeds``, spread over
    worker processes or Ray tasks (``bench.orchestration.executors``; ``shield``: see ``run_episodes``); returns
    {key: [episode metrics in seed order]}."""
    from tqdm import tqdm

    from bench.orchestration.executors import (
        run_tasks,  # lazy: Ray or a process pool: only to run tasks
    )

    workers = workers or os.cpu_count() or 2
    chunk = max(1, int(np.ceil(len(seeds) / workers)))
    tasks = [(key, p, sc, seeds[i:i + chunk], dens, ck, shield) for key, (p, sc, dens, ck) in cells.items()
             for i in range(0, len(seeds), chunk)]
    got: dict = {key: {} for key in cells}
    with tqdm(total=len(cells) * len(seeds), desc=desc, unit="episode", disable=not progress) as bar:
        for key, ss, eps in run_tasks(_task, tasks, workers, executor, address):
            got[key].update(zip(ss, eps))
            bar.update(len(ss))
    return {key: [got[key][s] for s in seeds] for key in cells}


def summarize(eps: list[dict]) -> dict:
    out = {"episodes": len(eps)}
    for k in METRICS:
        v = np.array([float(e.get(k, np.nan)) for e in eps], dtype=float)
        v = v[np.isfinite(v)]
        out[k] = float(v.mean()) if v.size else None
        out[k + "_ci95"] = float(1.96 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0
    return out


TRAINED = ("tricod",) + DRL  # the policies with training seeds


def evaluate(policies, scenarios, episodes: int | None = None, seed: int = 0, workers: int | None = None,
             density=None, progress: bool = True, seeds: list[int] | None = None, shield: dict | None = None,
             executor: str = "process", address: str | None = None, training_seeds: list[int] | None = None) -> dict:
    """{scenario: {policy: summary}} with per-episode results under ``"per_episode"``.  ``training_seeds``: a
    trained policy (``TRAINED``) is evaluated with the shipped checkpoint of each of these training seeds, as
    rows ``"<policy> s<k>"`` (default: seed 0's, as ``"<policy>"``); the planners once."""
    from agents.checkpoints import resolve_checkpoint  # no torch: finds the files only

    seeds = list(range(seed, seed + episodes)) if seeds is None else list(seeds)
    cells = {}
    for sc in scenarios:
        for p in policies:
            if training_seeds is None or p not in TRAINED:
                cells[sc, p] = (p, sc, density, None)
            else:  # every checkpoint found before any worker starts
                cells.update({(sc, f"{p} s{k}"): (p, sc, density, str(resolve_checkpoint(None, sc, p, seed=k)))
                              for k in training_seeds})
    eps = run_parallel(cells, seeds, workers, progress, shield=shield, executor=executor, address=address)
    table: dict = {sc: {} for sc in scenarios}
    for sc, p in cells:
        table[sc][p] = summarize(eps[sc, p]) | {"per_episode": eps[sc, p]}
    return table


def across_training_seeds(table: dict) -> dict:
    """{scenario: {policy: {metric: (mean, sd, k)}}} over the rows ``"<policy> s<k>"`` of ``table`` (the
    training seeds' episode means: their mean and standard deviation)."""
    out: dict = {}
    for sc, rows in table.items():
        groups: dict = {}
        for name, s in rows.items():
            base, _, tag = name.rpartition(" s")
            if base and tag.isdigit():
                groups.setdefault(base, []).append(s)
        for p, per in groups.items():
            out.setdefault(sc, {})[p] = {}
            for k in METRICS:
                v = np.array([s[k] for s in per if s[k] is not None], dtype=float)
                out[sc][p][k] = (float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size)) \
                    if v.size else None
    return out


def seeds_markdown(table: dict, training_seeds: list[int]) -> str:
    """The table across training seeds: mean +- standard deviation of the seeds' episode means."""
    cols = ("avg_speed", "avg_headway", "s1_share", "min_ttc", "collision", "passed", "reward")
    lines = [f"## Across training seeds {','.join(map(str, training_seeds))}\n\nmean +- standard deviation over "
             "the training seeds of each seed's mean over the episodes above.\n",
             "| scenario | model | seeds | avg speed m/s | avg HWD m | S1 share | min TTC s | collision rate | "
             "pass rate | reward |", "|---|---|---|---|---|---|---|---|---|---|"]
    for sc, rows in across_training_seeds(table).items():
        for p, m in rows.items():
            k = next((c[2] for c in m.values() if c is not None), 0)
            cells = ["-" if m[c] is None else f"{m[c][0]:.2f} +- {m[c][1]:.2f}" for c in cols]
            lines.append(f"| {sc} | {p} | {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def parse_seeds(text: str, option: str = "--seeds") -> list[int]:
    """``"0-99"`` or ``"3,5,8"`` -> seeds."""
    try:
        if "-" in text.strip("-"):
            lo, hi = (int(v) for v in text.split("-"))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"bench eval: {option} takes A-B or a comma-separated list of integers, got {text!r}")
    if not seeds:
        raise SystemExit(f"bench eval: {option} {text!r} names no seed")
    return seeds


def to_markdown(table: dict, command: str) -> str:
    lines = [f"# Evaluation\n\nMade with `{command}`; mean +- 95 % confidence half-width over episodes; "
             "the paper's value in brackets; *lane flow*: the fastest lane's pace ahead of the platoon "
             "(`world.metrics.lane_flow_bound`), what its speed can reach but for passing.\n",
             "| scenario | model | avg speed m/s | lane flow m/s | avg HWD m | leader gap m | cohesion | S1 share "
             "| min TTC s | max DRAC m/s^2 | collision rate | at fault | pass rate | cleared |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sc, rows in table.items():
        for p, s in rows.items():
            paper = PAPER.get(sc, {}).get("drl" if p in DRL else p)
            cells = []
            for k in TABLE:
                v = s[k]
                txt = "-" if v is None else f"{v:.2f} +- {s[k + '_ci95']:.2f}"
                if paper and k in PAPER_COLUMNS:
                    txt += f" [{paper[PAPER_COLUMNS.index(k)]:.2f}]"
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
                    w.writerow([sc, p, e.get("seed", "")] + [e.get(k, "") for k in METRICS])
