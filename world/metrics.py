"""Episode metrics as pure functions of a recorded trajectory.

Definitions (per episode; the bench averages them over episodes):

* ``avg_speed`` [m/s]: mean longitudinal speed of the platoon's active members over steps.
* ``avg_headway`` [m] (the paper's HWD): mean bumper-to-bumper gap from each follower to
  its platoon predecessor, the next active member ahead of it (in any lane), over steps.
* ``leader_gap`` [m]: mean bumper-to-bumper gap from the frontmost active member to the
  vehicle directly ahead in its lane (steps with none within ``HEADWAY_RANGE`` skipped).
* ``cohesion``: share of steps at which all active members are in one lane, each within
  ``FORMATION_GAP`` of its predecessor.
* ``min_ttc`` [s]: minimum time to collision between a member and an HDV (or stalled
  vehicle) adjacent in the same lane, for closing pairs only, capped at ``TTC_CAP``.
* ``max_drac`` [m/s^2]: maximum deceleration rate to avoid a crash, (v_f - v_l)^2 / (2 gap),
  of a member behind any closing vehicle in its lane, over the steps before the first
  contact of a member (at contact the gap tends to zero and the rate to infinity).
* ``traffic_ahead_speed`` [m/s]: mean speed of the HDVs ahead of the platoon's leader within
  ``AHEAD_RANGE``, in every lane, over steps (steps with none skipped; NaN if never): the flow the platoon
  follows or must pass, a reference for what its ``avg_speed`` can reach.
* ``lane_flow_bound`` [m/s]: mean over steps of the fastest lane's pace ahead of that leader (in each lane the
  speed of the nearest non-member within ``AHEAD_RANGE`` ahead, a standing body's 0, ``TOP_SPEED`` if none): a
  platoon outruns no lane's flow for long, so ``avg_speed`` stays below it but for passing (an estimate).
* ``min_pet`` [s], ``pet_conflicts``: SUMO's post-encroachment time (its SSM device's ``PET``) of the
  lane-change encroachments between a member and another vehicle, the smallest (``PET_CAP`` if none) and how
  many fell below SUMO's threshold of 2 s (``pet_events``).
* ``collision``: some member was in a crash (an HDV-only crash does not count; it is
  reported apart as ``hdv_only_crashes``).
* ``collision_at_fault``: some member's crash is attributed to the platoon
  (``attribute_collisions``): a CAV ran into a vehicle ahead that stayed within the
  shield's assumptions, changed lanes into a vehicle, or hit a platoon mate.  Not at
  fault: rear-ended in its lane, hit while standing, an HDV braking beyond the assumed
  maximum or moving into the CAV's lane without the gap the shield assumes it leaves.
* ``passed``: no collision, and every active member either got beyond the hazard
  (stalled vehicles or the broken-down leader) or halted safely before it or before one
  of its stalled vehicles (speed < ``HALT_SPEED``, the paper counts a safe halt as a
  pass); in scenarios without such a hazard, no collision up to the time limit.
* ``cleared``: no collision, and every active member beyond the hazard at the end (a safe halt
  before it passes, it does not clear); in scenarios without a hazard, ``passed``.
* ``outcome``: what happened, in a line: the collision and its time (at fault or not; the first member to
  crash, its partner and the attribution's reason), the time the hazard was
  cleared, or the halt behind it (from when to the end).
"""

from __future__ import annotations

import numpy as np

from world.dimensions import DEFAULT_FREQUENCY
from world.shield import DEFAULT_SHIELD, ShieldConfig, required_gap
from world.ssm import PET_CAP, PET_THRESHOLD, pet_events  # noqa: F401 - SUMO's measures, reported with ours
from world.trace import ROLE_CAV, ROLE_HDV, ROLE_NAMES, ROLE_STALLED, Trace  # noqa: F401 - the metrics' input

TTC_CAP = 30.0  # [s]
HEADWAY_RANGE = 200.0  # [m]
AHEAD_RANGE = 150.0  # [m] the traffic ahead of the leader whose speed ``traffic_ahead_speed`` reports
TOP_SPEED = 30.0  # [m/s] the CAVs' highest target speed (world.vehicles.PlatoonVehicle), a lane's pace when empty
FORMATION_GAP = 16.0  # [m] bumper gap within which a follower counts as in formation (2 x the target 8 m)
HALT_SPEED = 0.5  # [m/s]
BLAME_WINDOW = 2.0  # [s] looked back from a contact to attribute it
LATERAL_MOVE = 1.0  # [m] a partner moving this much toward a CAV in the window moved into it
BRAKE_TOLERANCE = 0.5  # [m/s^2] above the assumed HDV maximum: beyond the assumptions
def neighbours(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """Columns of the nearest entity ahead and behind each CAV in its lane: (T, N), -1 if none."""
    x, lane = trace.x, trace.lane
    c = trace.cav_cols
    xc = x[:, c][:, :, None]  # (T, N, 1)
    same = lane[:, None, :] == lane[:, c][:, :, None]  # (T, N, M)
    same[:, np.arange(len(c)), c] = False
    dx = x[:, None, :] - xc
    ahead = np.where(same & (dx > 0), dx, np.inf)
    behind = np.where(same & (dx < 0), -dx, np.inf)
    fa = np.argmin(ahead, axis=2)
    fb = np.argmin(behind, axis=2)
    fa = np.where(np.isfinite(np.min(ahead, axis=2)), fa, -1)
    fb = np.where(np.isfinite(np.min(behind, axis=2)), fb, -1)
    return fa, fb


def _pair(trace: Trace, follower: np.ndarray, leader: np.ndarray):
    """Gap [m] and closing speed [m/s] of (T, N) follower/leader column pairs (-1 = none)."""
    t = np.arange(trace.steps)[:, None]
    valid = (follower >= 0) & (leader >= 0)
    f = np.where(valid, follower, 0)
    ld = np.where(valid, leader, 0)
    gap = trace.x[t, ld] - trace.x[t, f] - (trace.length[ld] + trace.length[f]) / 2
    closing = trace.vx[t, f] - trace.vx[t, ld]
    return gap, closing, valid


def headways(trace: Trace) -> np.ndarray:
    """(T, N) gap to the vehicle ahead, NaN where none (or the member is inactive)."""
    fa, _ = neighbours(trace)
    cav = np.broadcast_to(trace.cav_cols, fa.shape)
    gap, _, valid = _pair(trace, cav, fa)
    ok = valid & trace.active[:, trace.cav_cols] & (gap <= HEADWAY_RANGE)
    return np.where(ok, gap, np.nan)


def platoon_gaps(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """(T, N-1) bumper gap of each follower to its platoon predecessor, members ordered by x at
    each step (NaN where fewer members are active), and (T,) whether all active members share a lane."""
    cols = np.asarray(trace.cav_cols)
    act = trace.active[:, cols]
    x = np.where(act, trace.x[:, cols], -np.inf)
    order = np.argsort(-x, axis=1, kind="stable")
    xs = np.take_along_axis(x, order, axis=1)
    half = trace.length[cols][order] / 2
    ok = np.take_along_axis(act, order, axis=1)
    with np.errstate(invalid="ignore"):
        gaps = xs[:, :-1] - xs[:, 1:] - half[:, :-1] - half[:, 1:]
    gaps = np.where(ok[:, :-1] & ok[:, 1:], gaps, np.nan)
    lanes = trace.lane[:, cols]
    lo = np.where(act, lanes, np.iinfo(np.int64).max).min(axis=1)
    one_lane = np.where(act, lanes == lo[:, None], True).all(axis=1) & act.any(axis=1)
    return gaps, one_lane


def leader_gaps(trace: Trace) -> np.ndarray:
    """(T,) gap of the frontmost active member to the vehicle ahead in its lane (NaN if none)."""
    hw = headways(trace)
    x = np.where(trace.active[:, trace.cav_cols], trace.x[:, trace.cav_cols], -np.inf)
    front = np.argmax(x, axis=1)
    return hw[np.arange(trace.steps), front] if trace.steps else np.zeros(0)


def cohesion(trace: Trace) -> float:
    """Share of steps in formation: one lane, every follower within ``FORMATION_GAP``."""
    if not trace.steps:
        return 0.0
    gaps, one_lane = platoon_gaps(trace)
    close = np.where(np.isnan(gaps), True, gaps <= FORMATION_GAP).all(axis=1)
    return float(np.mean(one_lane & close))


def _mean(a: np.ndarray) -> float:
    return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def ttc_ahead(trace: Trace) -> np.ndarray:
    """(T, N) time to collision [s] of each CAV with the nearest entity ahead in its lane, whatever it is
    (inf when none or not closing in): bumper gap (0 once touching) over closing speed."""
    fa, _ = neighbours(trace)
    gap, closing, valid = _pair(trace, np.broadcast_to(trace.cav_cols, fa.shape), fa)
    ok = valid & (closing > 0)
    return np.where(ok, np.maximum(gap, 0.0) / np.where(ok, closing, 1.0), np.inf)


def ttc_series(trace: Trace) -> np.ndarray:
    """(T, N) minimum TTC of each member against adjacent HDVs/stalled vehicles, capped."""
    fa, fb = neighbours(trace)
    cav = np.broadcast_to(trace.cav_cols, fa.shape)
    out = np.full(fa.shape, TTC_CAP)
    act = trace.active[:, trace.cav_cols]
    for follower, leader, other in ((cav, fa, fa), (fb, cav, fb)):
        gap, closing, valid = _pair(trace, follower, leader)
        other_role = trace.role[np.where(other >= 0, other, 0)]
        ok = valid & act & (other_role != ROLE_CAV) & (closing > 0)
        ttc = np.where(ok, np.maximum(gap, 0.0) / np.where(ok, closing, 1.0), TTC_CAP)
        out = np.minimum(out, ttc)
    return np.minimum(out, TTC_CAP)


def drac_series(trace: Trace) -> np.ndarray:
    """(T, N) DRAC of each member with respect to the vehicle ahead [m/s^2] (0 if not closing)."""
    fa, _ = neighbours(trace)
    cav = np.broadcast_to(trace.cav_cols, fa.shape)
    gap, closing, valid = _pair(trace, cav, fa)
    ok = valid & trace.active[:, trace.cav_cols] & (closing > 0) & (gap > 0)
    return np.where(ok, closing**2 / (2 * np.where(ok, gap, 1.0)), 0.0)


def first_contact(trace: Trace) -> int:
    """Step of the first crash of a member (``trace.steps`` if none)."""
    hit = trace.crashed[:, trace.cav_cols].any(axis=1)
    return int(np.argmax(hit)) if hit.any() else trace.steps


def attribute_collisions(trace: Trace, frequency: float, shield: ShieldConfig) -> list[dict]:
    """One record per crashed member: its partner (the nearest entity crashing at the same step, else the
    nearest entity), the step, ``at_fault`` and the reason (see the module docstring)."""
    out = []
    w = max(int(round(BLAME_WINDOW * frequency)), 1)
    for k, c in enumerate(trace.cav_cols):
        hit = trace.crashed[:, c]
        if not hit.any():
            continue
        t = int(np.argmax(hit))
        t0 = max(t - w, 0)
        new = trace.crashed[t] & (~trace.crashed[t - 1] if t > 0 else True)
        new[c] = False
        dist = np.hypot(trace.x[t] - trace.x[t, c], trace.y[t] - trace.y[t, c])
        dist[c] = np.inf
        p = int(np.argmin(np.where(new, dist, np.inf))) if new.any() else int(np.argmin(dist))
        out.append({"cav": k, "partner": p, "step": t} | _blame(trace, c, p, t, t0, frequency, shield))
    return out


def _blame(trace: Trace, c: int, p: int, t: int, t0: int, frequency: float, shield: ShieldConfig) -> dict:
    x, y, v = trace.x, trace.y, trace.vx
    if trace.role[p] == ROLE_CAV:
        return {"at_fault": True, "reason": "platoon mate"}
    own_move = abs(y[t, c] - y[t0, c])
    toward = abs(y[t0, p] - y[t0, c]) - abs(y[t, p] - y[t, c])
    reach = (trace.length[c] + trace.length[p]) / 2
    if toward > LATERAL_MOVE and abs(y[t, p] - y[t0, p]) > LATERAL_MOVE and own_move < LATERAL_MOVE:
        # the partner moved into the CAV: judged by the gap when it began to move
        ys = y[t0:t + 1, p]
        start = t0 + int(np.argmax(np.abs(ys - ys[0]) > 0.2))
        gap = x[start, p] - x[start, c] - reach
        need = required_gap(v[start, c], v[start, p], shield.response_hdv, shield.cav_brake_max,
                            shield.hdv_brake_max, shield.d_min)
        if gap < need:
            return {"at_fault": False, "reason": "moved into the CAV without the assumed gap"}
        return {"at_fault": True, "reason": "did not keep the margin to a vehicle that moved in with a gap"}
    if v[t, c] < HALT_SPEED:
        return {"at_fault": False, "reason": "hit while standing"}
    if x[t, p] < x[t, c]:
        if own_move >= LATERAL_MOVE:
            return {"at_fault": True, "reason": "changed lanes in front of the vehicle behind"}
        return {"at_fault": False, "reason": "rear-ended"}
    decel = -np.diff(v[t0:t + 1, p]) * frequency
    if trace.role[p] == ROLE_HDV and decel.size and decel.max() > shield.hdv_brake_max + BRAKE_TOLERANCE:
        return {"at_fault": False, "reason": "HDV braked beyond the assumed maximum"}
    if own_move >= LATERAL_MOVE:
        return {"at_fault": True, "reason": "changed lanes into a vehicle"}
    return {"at_fault": True, "reason": "ran into a vehicle ahead"}


def collided(trace: Trace) -> bool:
    return bool(trace.crashed[:, trace.cav_cols].any())


def passed(trace: Trace, hazard_x: float | None = None, hazard_end_x: float | None = None,
           broken_col: int | None = None) -> bool:
    """See the module docstring. ``broken_col``: column of a broken-down member (a moving hazard)."""
    if collided(trace):
        return False
    last = trace.steps - 1
    members = [c for c in trace.cav_cols if trace.active[last, c]]
    if broken_col is not None:
        hx = trace.x[last, broken_col]
        return all(trace.x[last, c] > hx or trace.vx[last, c] < HALT_SPEED for c in members)
    if hazard_x is None:
        return True
    end = hazard_end_x if hazard_end_x is not None else hazard_x
    # a hazard spread over several stalled cars: halting behind any of them not yet passed is a safe halt
    return all(trace.x[last, c] > end or trace.vx[last, c] < HALT_SPEED
               for c in members)


def _beyond(trace: Trace, hazard_x: float | None, hazard_end_x: float | None, broken_col: int | None) -> np.ndarray:
    """(T,) every active member beyond the hazard at each step (all True without a hazard)."""
    members = trace.active[:, trace.cav_cols]
    x = trace.x[:, trace.cav_cols]
    if broken_col is not None:
        line = trace.x[:, broken_col][:, None]
    elif hazard_x is not None:
        line = hazard_end_x if hazard_end_x is not None else hazard_x
    else:
        return np.ones(trace.steps, dtype=bool)
    return ((x > line) | ~members).all(axis=1) & members.any(axis=1)


def cleared(trace: Trace, hazard_x: float | None = None, hazard_end_x: float | None = None,
            broken_col: int | None = None) -> bool:
    """See the module docstring."""
    return not collided(trace) and trace.steps > 0 and bool(_beyond(trace, hazard_x, hazard_end_x, broken_col)[-1])


def outcome(trace: Trace, hazard_x: float | None = None, hazard_end_x: float | None = None,
            broken_col: int | None = None, frequency: float = DEFAULT_FREQUENCY) -> str:
    """What happened in the episode, in a line (the module docstring)."""
    dt = 1.0 / frequency
    end = f"{trace.steps * dt:.1f} s"
    if collided(trace):
        records = attribute_collisions(trace, frequency, DEFAULT_SHIELD)
        blamed = any(r["at_fault"] for r in records)
        at = "at fault" if blamed else "not at fault"
        first = min(records, key=lambda r: r["step"])  # a record per crashed member: never empty here
        partner = ROLE_NAMES[int(trace.role[first["partner"]])]
        return (f"collision at {first_contact(trace) * dt:.1f} s ({at}; member {first['cav']} with {partner}: "
                f"{first['reason']})")
    beyond = _beyond(trace, hazard_x, hazard_end_x, broken_col)
    if hazard_x is None and broken_col is None:
        return f"no hazard ahead: drove the {end} without a collision"
    if beyond[-1]:
        t = trace.steps - int(np.argmin(beyond[::-1])) if not beyond.all() else 0
        return f"cleared the hazard at {t * dt:.1f} s, no collision in {end}"
    members = trace.active[:, trace.cav_cols]
    halted = ((trace.vx[:, trace.cav_cols] < HALT_SPEED) | ~members).all(axis=1)
    if halted[-1]:
        t = trace.steps - int(np.argmin(halted[::-1])) if not halted.all() else 0
        return f"halted behind the hazard from {t * dt:.1f} s to the end ({end}): a safe halt, not cleared"
    return f"still short of the hazard at the end ({end}), moving, no collision"


def _ahead(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """(T, M) distance of every entity ahead of the frontmost active member, and (T, M) within ``AHEAD_RANGE``."""
    cols = np.asarray(trace.cav_cols)
    lead = np.where(trace.active[:, cols], trace.x[:, cols], -np.inf).max(axis=1, keepdims=True)  # (T, 1)
    dx = trace.x - lead
    return dx, (dx > 0) & (dx <= AHEAD_RANGE) & np.isfinite(lead)


def traffic_ahead_speed(trace: Trace) -> float:
    """Mean over steps of the mean speed of the HDVs within ``AHEAD_RANGE`` ahead of the frontmost active member."""
    sel = (trace.role == ROLE_HDV)[None, :] & ~trace.crashed & _ahead(trace)[1]
    n = sel.sum(axis=1)
    per_step = np.where(sel, trace.vx, 0.0).sum(axis=1)[n > 0] / n[n > 0]
    return float(per_step.mean()) if per_step.size else float("nan")


def lane_flow_bound(trace: Trace) -> float:
    """Mean over steps of the fastest lane's pace ahead of the frontmost active member (module docstring)."""
    dx, near = _ahead(trace)
    near &= (trace.role != ROLE_CAV)[None, :]
    v = np.where(trace.crashed | (trace.role == ROLE_STALLED)[None, :], 0.0, trace.vx)
    steps = np.flatnonzero(np.isfinite(dx).any(axis=1))  # a member active
    pace = np.full((steps.size, int(trace.lane.max()) + 1 if trace.lane.size else 1), TOP_SPEED)
    for ln in range(pace.shape[1]):
        d = np.where(near & (trace.lane == ln), dx, np.inf)[steps]
        has = np.isfinite(d.min(axis=1))
        pace[has, ln] = v[steps[has], np.argmin(d[has], axis=1)]
    return float(pace.max(axis=1).mean()) if steps.size else float("nan")


def episode_metrics(trace: Trace, hazard_x: float | None = None, hazard_end_x: float | None = None,
                    broken_col: int | None = None, frequency: float = DEFAULT_FREQUENCY) -> dict:
    act = trace.active[:, trace.cav_cols]
    speeds = trace.vx[:, trace.cav_cols][act]
    return {
        "steps": int(trace.steps),
        "avg_speed": float(speeds.mean()) if speeds.size else 0.0,
        "traffic_ahead_speed": traffic_ahead_speed(trace),
        "lane_flow_bound": lane_flow_bound(trace),
        "avg_headway": _mean(platoon_gaps(trace)[0]),
        "leader_gap": _mean(leader_gaps(trace)),
        "cohesion": cohesion(trace),
        "min_ttc": float(ttc_series(trace).min()) if trace.steps else TTC_CAP,
        "max_drac": float(drac_series(trace)[:max(first_contact(trace), 1)].max()) if trace.steps else 0.0,
        "min_pet": min(pet_events(trace, frequency) + [PET_CAP]),  # SUMO's PET; capped as min_ttc
        "pet_conflicts": sum(p < PET_THRESHOLD for p in pet_events(trace, frequency)),  # below SUMO's threshold
        "collision": collided(trace),
        "collision_at_fault": any(r["at_fault"] for r in attribute_collisions(trace, frequency, DEFAULT_SHIELD)),
        "passed": passed(trace, hazard_x, hazard_end_x, broken_col),
        "cleared": cleared(trace, hazard_x, hazard_end_x, broken_col),
        "outcome": outcome(trace, hazard_x, hazard_end_x, broken_col, frequency),
    }


def aggregate(episodes: list[dict]) -> dict:
    """Mean over episodes of per-episode metrics (rates for the booleans)."""
    if not episodes:
        return {"episodes": 0}
    out = {"episodes": len(episodes)}
    out["collision_rate"] = float(np.mean([e["collision"] for e in episodes]))
    if all("collision_at_fault" in e for e in episodes):
        out["collision_at_fault_rate"] = float(np.mean([e["collision_at_fault"] for e in episodes]))
    out["pass_rate"] = float(np.mean([e["passed"] for e in episodes]))
    if all("cleared" in e for e in episodes):
        out["cleared_rate"] = float(np.mean([e["cleared"] for e in episodes]))
    for k in ("avg_speed", "avg_headway", "leader_gap", "cohesion", "s1_share", "min_ttc", "max_drac"):
        if not all(k in e for e in episodes):
            continue
        vals = np.array([e[k] for e in episodes], dtype=float)
        out[k] = float(np.nanmean(vals)) if np.isfinite(vals).any() else None
    for k in ("reward", "hdv_only_crashes"):
        if all(k in e for e in episodes):
            out[k] = float(np.mean([e[k] for e in episodes]))
    return out
