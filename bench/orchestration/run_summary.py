"""The summary of a distributed run, from the stats files its processes wrote."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from world.metrics import aggregate


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _sum_flat(dicts) -> dict:
    out: dict = {}
    for d in dicts:
        for k, v in (d or {}).items():
            out[k] = out.get(k, 0) + v
    return out


def _sum_nested(dicts) -> dict:
    """``{key: {kind: n}}`` summed over processes (each key has one publisher and one receiver)."""
    out: dict = {}
    for d in dicts:
        for k, kinds in (d or {}).items():
            out[k] = _sum_flat([out.get(k), kinds])
    return dict(sorted(out.items()))


def _by_episode(parts) -> dict:
    """``{episode: {"injected": {key: {kind: n}}, "detected": {...}}}`` over every process."""
    eps = sorted({e for p in parts for f in ("faults_injected_by_episode", "faults_detected_by_episode")
                  for e in (p.get(f) or {})}, key=int)
    return {e: {"injected": _sum_nested((p.get("faults_injected_by_episode") or {}).get(e) for p in parts),
                "detected": _sum_nested((p.get("faults_detected_by_episode") or {}).get(e) for p in parts)}
            for e in eps}


def _percentiles(values) -> dict | None:
    """p50 / p99 / max of a list of times [ms] (realtime ticks' lateness), None without any."""
    if not values:
        return None
    v = np.asarray(values, dtype=float)
    return {"p50": round(float(np.percentile(v, 50)), 3), "p99": round(float(np.percentile(v, 99)), 3),
            "max": round(float(v.max()), 3)}


def _stages(coord: dict, world: dict) -> dict:
    """p50 / p99 [ms] of each stage of a tick (the coordinator's ``stage_ms`` and the command's transit)."""
    lists = dict(coord.get("stage_ms") or {})
    lists["decide"] = coord.get("decision_ms") or []
    lists["command_transit"] = world.get("command_transit_ms") or []
    return {k: {"p50": round(float(np.percentile(v, 50)), 3), "p99": round(float(np.percentile(v, 99)), 3)}
            for k, v in lists.items() if v}


def _cpu_per_tick(world: dict, coord: dict, agents: list[dict]) -> dict | None:
    """CPU time [ms] per tick of each role from its ready to its end, every thread of the process (Zenoh's
    included): the world's covers its highway-env steps too; ``agent`` is the mean over the agents."""
    steps = int(world.get("steps", 0))
    if not steps or "cpu_s" not in world:
        return None
    cpu = {"world": world["cpu_s"], "coordinator": coord.get("cpu_s")}
    a = [x["cpu_s"] for x in agents if "cpu_s" in x]
    cpu["agent"] = sum(a) / len(a) if a else None
    return {k: round(v * 1e3 / steps, 3) for k, v in cpu.items() if v is not None}


def summarize(work: Path, n: int) -> dict:
    world = _read(work / "summary.json") or _read(work / "world0.json")
    coord = _read(work / "coordinator0.json")
    agents = [_read(work / f"agent{v}.json") for v in range(n)]
    eps = world.get("episodes", [])
    s = aggregate(eps)
    lat = np.array(world.get("latency_ms", []), dtype=float)
    parts = [world, coord, *agents]
    rejected = _sum_flat(p.get("rejected") for p in parts)
    injected = _sum_flat(p.get("faults_injected") for p in parts)
    detected = _sum_flat(p.get("faults_detected") for p in parts)
    s.update({
        "fallbacks": int(world.get("fallbacks", 0)),
        "fallback_steps": int(world.get("fallback_steps", 0)),
        "deadline_misses": int(world.get("deadline_misses", 0)),
        "missed_ticks": world.get("missed_ticks", []),  # [episode, step] of each
        "rejected_messages": int(sum(rejected.values())),
        "rejected_by_reason": rejected,
        "steps": int(world.get("steps", 0)),
        "first_state_time": world.get("first_state_time"),
        "replaced_actions": int(coord.get("replaced", 0)),
        "stand_ins": int(coord.get("stand_ins", 0)),
        # a plug-in policy's failed calls (each the tick's stand-in), the first message, calls over one tick
        "policy_errors": int(sum(a.get("policy_errors", 0) for a in agents)),
        "policy_error": next((a["policy_error"] for a in agents if a.get("policy_error")), None),
        "policy_over_budget": int(sum(a.get("policy_over_budget", 0) for a in agents)),
        # a user's projection (agents.interface): its label, failed calls (the built-in's tick), the ticks whose
        # joint action the built-in shield finds unsafe (driven as they are)
        "projection": coord.get("projection"),
        "projection_errors": coord.get("projection_errors"),
        "projection_unsafe": coord.get("projection_unsafe"),
        # real time (agents.tricod.execution): ticks on an earlier state's plan, CAVs braked by the world's check,
        # plans of an earlier state taken after their tick, reused proposals, the state's age at the decision
        "held_ticks": int(world.get("held_ticks", 0)),
        "check_brakes": int(world.get("check_brakes", 0)),
        "plans_ended": int(world.get("plans_ended", 0)),
        "late_plans": int(world.get("late_plans", 0)),
        "stale_proposals": int(coord.get("stale_proposals", 0)),
        "state_age_ms": _percentiles(coord.get("state_age_ms")),
        "command_lag_max": max(coord.get("command_lag") or [0]),
        "lookahead_ticks": int(coord.get("lookahead_ticks", 0)),  # decided on the scene where the command applies
        "lookahead_max": int(coord.get("lookahead_max", 0)),
        "mode_switches": int(coord.get("mode_switches", 0)),
        "agents_lost": int(coord.get("agents_lost", 0)),
        "agents_joined": int(coord.get("agents_joined", 0)),
        "latency_p50_ms": float(np.percentile(lat, 50)) if lat.size else None,
        "latency_p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
        "latency_max_ms": float(lat.max()) if lat.size else None,
        "latency_ms": lat.tolist(),
        "log_ms_per_tick_p50": float(np.percentile(world["log_ms"], 50)) if world.get("log_ms") else None,
        "stage_ms": _stages(coord, world),
        "cpu_ms_per_tick": _cpu_per_tick(world, coord, agents),
        "tick_jitter_ms": _percentiles(world.get("tick_late_ms")),
        "faults_injected": injected,
        "faults_detected": detected,
        "faults_detected_by_process": {name: part["faults_detected_by_key"] for name, part in
                                       [("world", world), ("coordinator", coord)] +
                                       [(f"agent{v}", a) for v, a in enumerate(agents)]
                                       if part.get("faults_detected_by_key")},
        "faults_injected_by_key": _sum_nested(p.get("faults_injected_by_key") for p in parts),
        "faults_detected_by_key": _sum_nested(p.get("faults_detected_by_key") for p in parts),
        "faults_by_episode": _by_episode(parts),
        "faults_delayed": int(sum(int(part.get("faults_delayed", 0) or 0) for part in parts)),
        "per_episode": eps,
    })
    return s


def format_summary(s: dict) -> str:
    keys = ["episodes", "collision_rate", "pass_rate", "cleared_rate", "avg_speed", "avg_headway", "leader_gap", "cohesion", "s1_share",
            "min_ttc", "max_drac", "reward",
            "steps", "fallbacks", "fallback_steps", "deadline_misses", "held_ticks", "check_brakes", "rejected_messages",
            "replaced_actions", "stand_ins", "stale_proposals", "policy_errors",
            "mode_switches", "agents_lost", "agents_joined", "latency_p50_ms", "latency_p99_ms", "latency_max_ms",
            "startup_s"]
    lines = [f"{'metric':<20}{'value':>14}"]
    for k in keys:
        v = s.get(k)
        txt = "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))
        lines.append(f"{k:<20}{txt:>14}")
    if s.get("tick_jitter_ms"):
        j = s["tick_jitter_ms"]
        lines.append(f"{'tick_jitter_ms':<20}{'p50 %.2f p99 %.2f max %.2f' % (j['p50'], j['p99'], j['max']):>14}")
    if s.get("interrupted"):
        ep = s.get("interrupted_episode")
        lines.append(f"interrupted by {s['interrupted']}: {s.get('episodes_completed', 0)} episodes completed"
                     + (f", episode {ep} cut short" if ep is not None else ""))
    if s.get("projection"):
        lines.append(f"{s['projection']}: {s['projection_unsafe']} ticks the built-in shield finds unsafe, "
                     f"{s['projection_errors']} failed calls (each the built-in projection's tick)")
    if s.get("policy_error"):
        lines.append(f"{s['policy_errors']} failed policy calls (each the tick's stand-in), the first: "
                     f"{s['policy_error']}")
    for e in s.get("per_episode", [])[:20]:
        if e.get("outcome"):
            lines.append(f"episode seed {e.get('seed')} ({e.get('variant', '')}): {e['outcome']}")
    if s.get("record"):
        lines.append(f"recording: {s['record']}")
    return "\n".join(lines)
