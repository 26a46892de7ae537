"""``bench analyze RUN.rrd --collisions``: what happened before each collision of a recording.

For each member that crashed: when, with what (the partner the attribution names, its role and the geometry at
contact), whether the member was at fault and why (``world.metrics.attribute_collisions``, from the states
alone), and how the world executed the platoon's commands over the window the attribution looks back on (fresh,
held from an earlier state's plan, or the fallback; the member's emergency brakes).  A caused collision of a
fault campaign is explained from its recording, not guessed.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from dashboards.analyze import episode_trace
from dashboards.rrd_read import RecordedRun, load_run
from world.actions import COMMAND_KINDS
from world.dimensions import DEFAULT_FREQUENCY
from world.metrics import BLAME_WINDOW, ROLE_NAMES, attribute_collisions
from world.shield import DEFAULT_SHIELD


def collision_reports(run: RecordedRun) -> list[dict]:
    """One record per crashed member of every episode of ``run``."""
    freq = float(run.config.get("frequency") or DEFAULT_FREQUENCY)
    window = max(int(round(BLAME_WINDOW * freq)), 1)
    out = []
    for ep in run.episode_ids():
        trace, _ = episode_trace(run, ep)
        ticks = run.episode(ep)["ticks"]
        seed = run.episodes.get(int(ticks[0]), {}).get("seed")
        for r in attribute_collisions(trace, freq, DEFAULT_SHIELD):
            c, p, t = int(trace.cav_cols[r["cav"]]), r["partner"], r["step"]
            span = [int(k) for k in ticks[max(t - window, 0):t]]
            how = Counter(run.executed[k]["how"] for k in span if k in run.executed)
            kinds = [COMMAND_KINDS[int(np.asarray(run.commands[k]["kind"]).reshape(-1)[r["cav"]])]
                     for k in span if k in run.commands and "kind" in run.commands[k]]
            offsets = [run.executed[k]["plan_offset"] for k in span if k in run.executed]
            out.append({
                "episode": ep, "seed": seed, "time_s": round(t / freq, 2), "member": r["cav"],
                "partner": ROLE_NAMES[int(trace.role[p])], "at_fault": r["at_fault"],
                "reason": r["reason"], "member_speed": round(float(trace.vx[t, c]), 2),
                "partner_speed": round(float(trace.vx[t, p]), 2),
                "dx": round(float(trace.x[t, p] - trace.x[t, c]), 2),
                "dy": round(float(trace.y[t, p] - trace.y[t, c]), 2),
                "window_s": round(len(span) / freq, 2), "executed": dict(how),
                "max_plan_offset": max(offsets, default=0), "member_brakes": kinds.count("brake"),
                "member_fallbacks": kinds.count("fallback")})
    return out


def format_reports(reports: list[dict]) -> str:
    if not reports:
        return "no collision"
    lines = []
    for r in reports:
        ex = ", ".join(f"{k} {v}" for k, v in sorted(r["executed"].items())) or "not recorded"
        lines.append(
            f"episode {r['episode']} (seed {r['seed']}), {r['time_s']} s: member {r['member']} "
            f"({r['member_speed']} m/s) with {r['partner']} ({r['partner_speed']} m/s, {r['dx']:+} m ahead, "
            f"{r['dy']:+} m aside): {'at fault' if r['at_fault'] else 'not at fault'}, {r['reason']}; the "
            f"{r['window_s']} s before: ticks {ex}, plans up to {r['max_plan_offset']} ticks old, the member's "
            f"emergency brakes {r['member_brakes']}, fallbacks {r['member_fallbacks']}")
    return "\n".join(lines)


def main(args) -> int:
    for p in args.recordings:
        print(f"{p}:\n{format_reports(collision_reports(load_run(p)))}")
    return 0
