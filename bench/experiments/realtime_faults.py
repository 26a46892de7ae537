"""``bench faults campaign --mode realtime`` and ``bench faults sweep``: what a lossy, late link does to the platoon.

Real time is not deterministic, so every faulted episode is paired with the fault-free real-time episode of its
seed (the ``baseline`` case, or the sweep's cell loss 0 / delay 0), and a second fault-free run of the same
seeds (``null``) measures the pairing's own noise: a speed ratio or a collision difference inside the null
pair's is not the fault's.  Runs go one at a time (real time needs the host's cores) in chunks of ``CHUNK``
seeds (consecutive episodes of one ``bench run``); each finished chunk is a row appended to ``rows.jsonl`` in the
output directory, and a restarted command skips the rows it finds there (hours of real time resume where they
stopped).  Tables: ``campaign.{json,md}``, ``sensitivity.{json,md,png}``.

Delay in the sweep is the state -> command delay: half on the world's messages (state and observations), half
on the commands; loss is on the four tick topics (state, observations, proposals, commands).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.experiments.campaign import RESTART_AT, TOPICS, _restarter
from bench.experiments.progress import append_row, read_rows
from bench.orchestration.launcher import RunOptions, run
from bench.runtime.node_common import source_commit
from world.scenario_config import PAPER_SCENARIOS

CHUNK = 5  # seeds per run (a row)
SCENARIOS = PAPER_SCENARIOS
SWEEP_SCENARIOS = ("human_interference", "traffic_accident")
LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DELAYS_MS = (0, 40, 80, 150)  # state -> command


def _all(**rule) -> list[dict]:
    return [{"key": k, **rule} for k in TOPICS.values()]


def _cell(loss: float, total_ms: float) -> list[dict]:
    """A sweep cell's rules: ``loss`` on the four tick topics, half of the state -> command delay on the world's
    messages (state, observations), half on the commands; one rule per key (the first matching rule applies)."""
    delayed = {TOPICS["state"], TOPICS["obs"], TOPICS["command"]}
    rules = [{"key": k, **({"drop": loss} if loss else {}), **({"delay_ms": total_ms / 2} if total_ms and k in delayed
                                                               else {})} for k in TOPICS.values()]
    return [r for r in rules if len(r) > 1]


CASES = {  # name -> fault plan rules, or a shipped link profile, or a process fault
    "baseline": {"rules": []},
    "null": {"rules": []},  # fault-free again: the pairing's noise floor
    "drop 10%": {"rules": _all(drop=0.1)},
    "drop 30%": {"rules": _all(drop=0.3)},
    "delay 40 ms": {"rules": [{"key": TOPICS[t], "delay_ms": 40.0} for t in ("state", "obs", "command")]},
    "delay 100 ms": {"rules": [{"key": TOPICS[t], "delay_ms": 100.0} for t in ("state", "obs", "command")]},
    "burst loss": {"rules": _all(burst_enter=0.05, burst_leave=0.25, burst_drop=1.0)},  # ~17 % lost, in bursts
    "link dsrc_80211p": {"profile": "dsrc_80211p"},
    "link lte_uu": {"profile": "lte_uu"},
    "agent1 restart": {"restart": "agent1"},
}


def chunks(seeds: list[int]) -> list[list[int]]:
    return [seeds[i:i + CHUNK] for i in range(0, len(seeds), CHUNK)]


def run_row(scenario: str, policy: str, seeds: list[int], fault: dict, port: int, max_steps: int | None = None,
            seed_plan: int = 1, rt_priority: int = 0) -> dict:
    """One real-time run of ``seeds`` under ``fault``: the row's per-episode metrics and run counters
    (``rt_priority``: the run's processes under SCHED_RR, so that other load on the host waits for a tick)."""
    endpoint = f"tcp/127.0.0.1:{port}"
    opts = RunOptions(scenario=scenario, seed=seeds[0], episodes=len(seeds), policy=policy, endpoint=endpoint,
                      mode="realtime", max_steps=max_steps, rt_priority=rt_priority)
    hook, path = None, None
    if fault.get("rules"):
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
            f.write(json.dumps({"seed": seed_plan, "rules": fault["rules"]}))
        path = opts.faults = f.name
    elif fault.get("profile"):
        opts.faults = fault["profile"]
    elif fault.get("restart"):
        hook = _restarter(endpoint, fault["restart"], RESTART_AT)
    t0 = time.time()
    try:
        s = run(opts, on_started=hook)
    finally:
        if path:
            Path(path).unlink()
        if hook is not None and hasattr(hook, "bus"):
            hook.bus.close()
    keep = ("steps", "deadline_misses", "held_ticks", "fallback_steps", "check_brakes", "stale_proposals",
            "stand_ins", "late_plans", "state_age_ms", "latency_p50_ms", "latency_p99_ms", "command_lag_max")
    return {"episodes": [{k: e.get(k) for k in ("seed", "avg_speed", "collision", "collision_at_fault", "min_ttc",
                                                 "passed", "cleared", "outcome", "steps")} for e in s["per_episode"]],
            **{k: s.get(k) for k in keep}, "rt_priority": rt_priority, "seconds": round(time.time() - t0, 1)}


# ------------------------------------------------------------------ resuming rows
def load_rows(out: Path) -> list[dict]:
    return read_rows(out / "rows.jsonl")


def commits(rows: list[dict]) -> str:
    """The commits the rows were run at, for a table's header (rows before rows carried one: "unrecorded")."""
    seen = sorted({(r.get("commit") or "unrecorded")[:12] for r in rows})
    return ", ".join(seen) if seen else "none"


def _key(row: dict) -> tuple:
    return (row["policy"], row["scenario"], row["case"], tuple(row["seeds"]))


def run_rows(todo: list[dict], out: Path, port: int, max_steps: int | None = None, rt_priority: int = 0) -> list[dict]:
    """Run every row of ``todo`` not yet in ``out/rows.jsonl`` (appended as each finishes); all rows."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    done = {_key(r) for r in load_rows(out)}
    left = [t for t in todo if _key(t) not in done]
    commit = source_commit() if left else None
    with tqdm(total=len(todo), initial=len(todo) - len(left), desc="real-time faults", unit="row") as bar:
        for t in left:
            res = run_row(t["scenario"], t["policy"], t["seeds"], t["fault"], port, max_steps, rt_priority=rt_priority)
            append_row(out / "rows.jsonl", {k: v for k, v in t.items() if k != "fault"} | res | {"commit": commit})
            bar.update(1)
    return load_rows(out)


# ------------------------------------------------------------------ pairing
def paired(rows: list[dict], base_case) -> list[dict]:
    """Per (policy, scenario, case): the faulted episodes against the baseline's of the same seeds."""
    eps: dict = {}
    for r in rows:
        for e in r["episodes"]:
            eps[(r["policy"], r["scenario"], r["case"], e["seed"])] = e
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["policy"], r["scenario"], r["case"]), []).append(r)
    out = []
    for (policy, scenario, case), rs in groups.items():
        base = base_case(case)
        pairs = [(e, eps.get((policy, scenario, base, e["seed"]))) for r in rs for e in r["episodes"]]
        pairs = [(e, b) for e, b in pairs if b is not None]
        if not pairs:
            continue
        steps = sum(r["steps"] or 0 for r in rs)
        ages = [r["state_age_ms"] for r in rs if r.get("state_age_ms")]
        speed = float(np.mean([e["avg_speed"] for e, _ in pairs]))
        base_speed = float(np.mean([b["avg_speed"] for _, b in pairs]))
        out.append({
            "policy": policy, "scenario": scenario, "case": case, **{k: rs[0][k] for k in ("loss", "delay_ms")
                                                                      if k in rs[0]},
            "seeds": sorted(e["seed"] for e, _ in pairs),
            "collisions": sum(int(e["collision"]) for e, _ in pairs),
            "baseline_collisions": sum(int(b["collision"]) for _, b in pairs),
            "caused": sum(max(0, int(e["collision"]) - int(b["collision"])) for e, b in pairs),
            "caused_outcomes": [f"seed {e['seed']}: {e.get('outcome') or 'collision'}" for e, b in pairs
                                if e["collision"] and not b["collision"]],
            "largest_drop": _drop(pairs),
            "at_fault": sum(int(e["collision_at_fault"]) for e, _ in pairs),
            "speed": round(speed, 3), "baseline_speed": round(base_speed, 3),
            "speed_ratio": round(speed / base_speed, 3) if base_speed > 0 else None,
            "min_ttc": round(min(e["min_ttc"] for e, _ in pairs), 3),
            "held_share": round(sum(r["held_ticks"] or 0 for r in rs) / max(steps, 1), 3),
            "fallback_share": round(sum(r["fallback_steps"] or 0 for r in rs) / max(steps, 1), 3),
            "check_brakes": sum(r["check_brakes"] or 0 for r in rs),
            "stale_proposals": sum(r["stale_proposals"] or 0 for r in rs),
            "stand_ins": sum(r["stand_ins"] or 0 for r in rs),
            "command_lag_max": max((r.get("command_lag_max") or 0 for r in rs), default=0),
            "cleared": _share(e.get("cleared") for e, _ in pairs),
            "baseline_cleared": _share(b.get("cleared") for _, b in pairs),
            "state_age_p50_ms": round(float(np.median([a["p50"] for a in ages])), 1) if ages else None,
            "state_age_p99_ms": round(max(a["p99"] for a in ages), 1) if ages else None,
        })
    return out


def _drop(pairs) -> str | None:
    """The episode that lost the most speed against its pair, and what happened in it."""
    e, b = min(pairs, key=lambda p: p[0]["avg_speed"] - p[1]["avg_speed"])
    if e["avg_speed"] >= b["avg_speed"]:
        return None
    return (f"seed {e['seed']} {b['avg_speed']:.1f} -> {e['avg_speed']:.1f} m/s"
            + (f": {e['outcome']}" if e.get("outcome") else ""))


def _share(flags) -> float | None:
    """The share of True among the known flags (None: rows from before the field was kept)."""
    known = [bool(f) for f in flags if f is not None]
    return round(sum(known) / len(known), 3) if known else None


# ------------------------------------------------------------------ the two experiments
def campaign_rows(scenarios, seeds, policy: str, cases) -> list[dict]:
    """The campaign's rows, the fault-free pair first (every faulted row is judged against it)."""
    order = ["baseline", "null"] + [c for c in cases if c not in ("baseline", "null")]
    return [{"experiment": "campaign", "policy": policy, "scenario": sc, "case": c, "seeds": ch, "fault": CASES[c]}
            for ch in chunks(seeds) for c in order for sc in scenarios]


def sweep_cell(loss: float, delay_ms: float) -> str:
    return f"loss {int(round(loss * 100))}% delay {int(delay_ms)} ms"


def sweep_rows(scenarios, seeds, policies: dict, losses=LOSSES, delays=DELAYS_MS) -> list[dict]:
    """``policies``: name -> "grid" (every loss x delay) or "axes" (loss at delay 0, delay at loss 0)."""
    if 0.0 not in losses or 0 not in delays:
        raise ValueError(f"the sweep needs loss 0 and delay 0 (the fault-free cell every cell is paired with); got "
                         f"losses {list(losses)}, delays {list(delays)}")
    out = []
    for ch in chunks(seeds):
        for policy, shape in policies.items():
            cells = [(lo, d) for d in delays for lo in losses
                     if shape == "grid" or lo == 0.0 or d == 0]
            for lo, d in cells:
                for sc in scenarios:
                    rules = _cell(lo, d)
                    out.append({"experiment": "sweep", "policy": policy, "scenario": sc, "case": sweep_cell(lo, d),
                                "loss": lo, "delay_ms": d, "seeds": ch, "fault": {"rules": rules}})
    return out
