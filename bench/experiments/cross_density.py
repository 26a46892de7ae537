"""``bench eval --cross-density``: policies trained at one density level, applied at each.

The paper's cross-validation table ("Performance under different difficulty transfer
settings"): evaluation reward and collision rate of TriCoD and a DRL baseline trained at
simple / medium / hard (10 / 20 / 30 veh/km/lane) and applied at each level.  The paper
does not name the scenario; we use one (default ``traffic_accident``).  A policy trained
at ``level`` is ``agents/trained/<algo>_<scenario>_<level>.zip``; at the scenario's own
density (medium) it is the shipped ``<algo>_<scenario>.zip``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from agents.checkpoints import TRAINED_DIR, shipped
from bench.experiments.evaluate import METRICS, run_parallel, summarize
from world.scenario_config import DENSITY_LEVELS, load_scenario_file
from world.typed_config import ConfigError

LEVELS = ("simple", "medium", "hard")
# (trained, applied): (reward ours, reward DRL, collision ours, collision DRL)
PAPER = {("hard", "simple"): (54.73, 50.24, 0.00, 0.12), ("hard", "medium"): (53.49, 47.55, 0.00, 0.17),
         ("hard", "hard"): (54.70, 16.87, 0.02, 0.78), ("medium", "simple"): (54.60, 46.75, 0.00, 0.15),
         ("medium", "medium"): (51.64, 50.72, 0.00, 0.09), ("medium", "hard"): (49.57, 4.17, 0.05, 1.00),
         ("simple", "simple"): (53.56, 47.73, 0.03, 0.18), ("simple", "medium"): (49.83, 47.05, 0.07, 0.27),
         ("simple", "hard"): (35.48, 6.47, 0.37, 1.00)}


def level_checkpoint(algo: str, scenario: str, level: str) -> Path:
    """The policy of ``algo`` trained on ``scenario`` at density ``level``; a clear error if missing."""

    p = TRAINED_DIR / f"{algo}_{scenario}_{level}.zip"
    if p.is_file():
        return p
    own = {v.density for v in load_scenario_file(scenario).variants.values()}  # what the shipped one saw
    if own == {DENSITY_LEVELS[level]} and shipped(algo, scenario).is_file():
        return shipped(algo, scenario)
    raise ConfigError(f"cross-density: no {algo} policy trained at {level} on {scenario} (expected {p}); "
                      f"train it: bench train --algo {algo} --scenario {scenario} --density {level} "
                      f"--out runs/train/{algo}_{scenario}_{level}_s0 && cp runs/train/{algo}_{scenario}_{level}_s0/"
                      f"final.zip {p}")


def cross_density(policies, scenario: str, seeds: list[int], workers=None, progress: bool = True) -> dict:
    """{(policy, trained, applied): summary with per-episode results}."""

    cells = {}
    for p in policies:
        for tr in LEVELS:
            ck = str(level_checkpoint(p, scenario, tr))
            for ap in LEVELS:
                cells[p, tr, ap] = (p, scenario, ap, ck)
    eps = run_parallel(cells, seeds, workers, progress, desc="cross-density")
    return {key: summarize(e) | {"per_episode": e, "checkpoint": cells[key][3]} for key, e in eps.items()}


def to_markdown(table: dict, policies, scenario: str, command: str) -> str:
    ours, drl = policies[0], policies[1] if len(policies) > 1 else None
    lines = [f"# Cross-density transfer ({scenario})\n\nMade with `{command}`; mean +- 95 % confidence "
             "half-width over episodes; the paper's value in brackets (the paper does not name its scenario).\n",
             f"| trained at | applied at | reward {ours} | reward {drl} | collision rate {ours} | "
             f"collision rate {drl} |", "|---|---|---|---|---|---|"]
    for tr in reversed(LEVELS):  # the paper's order: hard, medium, simple
        for ap in LEVELS:
            paper = PAPER[tr, ap]
            cells = []
            for col, (metric, p) in enumerate((("reward", ours), ("reward", drl), ("collision", ours),
                                               ("collision", drl))):
                s = table.get((p, tr, ap))
                ours_txt = "-" if s is None or s[metric] is None else f"{s[metric]:.2f} +- {s[metric + '_ci95']:.2f}"
                cells.append(f"{ours_txt} [{paper[col]:.2f}]")
            lines.append(f"| {tr} | {ap} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write(table: dict, out: Path, md: str) -> None:

    out.mkdir(parents=True, exist_ok=True)
    (out / "cross_density.md").write_text(md + "\n")
    with open(out / "cross_density.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy", "trained", "applied", "seed"] + list(METRICS))
        for (p, tr, ap), s in table.items():
            for e in s["per_episode"]:
                w.writerow([p, tr, ap, e.get("seed", "")] + [e.get(k, "") for k in METRICS])
    (out / "cross_density.json").write_text(json.dumps(
        [{"policy": p, "trained": tr, "applied": ap} | {k: v for k, v in s.items() if k != "per_episode"}
         for (p, tr, ap), s in table.items()], indent=1))
