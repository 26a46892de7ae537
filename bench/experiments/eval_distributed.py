"""``bench eval --distributed K``: the first K seeds of the TriCoD evaluation, again through ``bench run``.

Each seed runs as a real distributed episode (Zenoh router, world server, one agent process
per CAV, coordinator; lockstep) and its metrics must equal the in-process ones to the last
digit.  Only ``tricod`` runs this way: the DRL baselines choose a central joint action and
SuPLC/SiPLC are planners over the whole platoon, none of which is a per-CAV agent process.
"""

from __future__ import annotations

import math

from bench.experiments.evaluate import METRICS
from bench.orchestration.launcher import RunOptions, run


def _same(a, b) -> bool:
    a, b = float("nan" if a is None else a), float("nan" if b is None else b)
    return a == b or (math.isnan(a) and math.isnan(b))


def compare_subset(table: dict, scenarios, seeds: list[int], endpoint: str = "tcp/127.0.0.1:7461") -> list[dict]:
    """One row per (scenario, seed): in-process vs ``bench run`` metrics and whether they agree."""

    rows = []
    for sc in scenarios:
        inproc = {e["seed"]: e for e in table[sc]["tricod"]["per_episode"]}
        for s in seeds:
            d = run(RunOptions(scenario=sc, policy="tricod", seed=s, endpoint=endpoint))["per_episode"][0]
            diff = [k for k in METRICS if not _same(inproc[s][k], d[k])]
            rows.append({"scenario": sc, "seed": s, "inprocess": {k: inproc[s][k] for k in METRICS},
                         "distributed": {k: d[k] for k in METRICS}, "differs": diff})
    return rows


def to_markdown(rows: list[dict], command: str) -> str:
    lines = [f"## The same episodes through the distributed bench\n\n`{command}` also ran the first seeds of "
             "TriCoD through `bench run` (router, world server, one agent process per CAV, coordinator; "
             f"lockstep). Equal = all {len(METRICS)} metrics ({', '.join(METRICS)}) identical to the last digit.\n",
             "| scenario | seed | reward in-process | reward bench run | collision | passed | equal |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        i, d = r["inprocess"], r["distributed"]
        lines.append(f"| {r['scenario']} | {r['seed']} | {i['reward']!r} | {d['reward']!r} | "
                     f"{d['collision']:g} | {d['passed']:g} | "
                     f"{'yes' if not r['differs'] else 'NO: ' + ', '.join(r['differs'])} |")
    return "\n".join(lines)
