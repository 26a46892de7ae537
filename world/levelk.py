"""Level-K drivers: the game a level-k HDV plays each decision (pure numpy, no simulator).

Level-K reasoning (Stahl & Wilson 1995; for traffic e.g. Li et al., "Game theoretic
modeling of driver and vehicle interactions for verification and validation of
autonomous vehicle control systems", IEEE TCST 2018):

* level 0 is the non-strategic driver.  As a *prediction* of others it is IDM car
  following in the lane(s) a vehicle occupies, holding its current speed as desired
  speed (a level-0 prediction does not foresee lane changes);
* a level-k driver (k >= 1) chooses among the paper's five meta-actions the one whose
  short look-ahead, with every neighbour (HDV or CAV: the platoon included) predicted as
  a level-(k-1) driver, scores best.  A level-2 driver therefore first solves each
  neighbour's level-1 choice (with everybody else, itself included, at level 0), then
  its own against those choices.

The objective values the driver's own progress (mean predicted speed over the horizon,
its desired speed as the most it aims for) and penalises only its *own* predicted
collisions: a level-k driver does not care how hard others must brake for it, which is
what makes it adversarial (it cuts in wherever its prediction says the follower can
still brake in time).  A lane change must gain ``lane_change_gain`` [m/s] of mean speed
over keeping the lane (a driver's own threshold, as MOBIL's).

Look-ahead model: every vehicle follows IDM (``IDM`` nominal parameters for others,
the driver's own for itself) with its leader the nearest vehicle ahead in any lane it
occupies; a vehicle changing lanes occupies both lanes for ``lane_change_s`` and then
the target lane, and the vehicles of its target lane brake for it only ``reaction_s``
after it starts to move (so a driver does not count on others braking at once); accelerations are clipped to +-``ACC_MAX`` (highway-env's
``IDMVehicle.ACC_MAX``), nobody reverses, stalled vehicles stand.  A collision is a
bumper gap under ``collision_margin`` in a shared lane.  All candidate worlds of one
decision (five for level 1, five per neighbour plus five for level 2) roll out as one
batch in a numba kernel (cached on disk; it stays in this file, as numba's cache is
keyed on the file of the compiled function).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, RIGHT
from world.dimensions import IDM_DEFAULTS

ACC_MAX = 6.0  # [m/s^2] highway-env IDMVehicle.ACC_MAX: the clip of every HDV's acceleration
IDM = IDM_DEFAULTS  # the nominal parameters of the others (highway-env IDMVehicle defaults)
PREFERENCE = (CRUISE, ACCELERATE, DECELERATE, LEFT, RIGHT)  # ties go to the first


@dataclass(frozen=True)
class GameParams:
    """Constants of the look-ahead (``configs/scenarios/*.yaml``, key ``levelk``)."""

    horizon_s: float = 3.0
    dt_s: float = 0.25
    speed_step: float = 2.5  # [m/s] ACCELERATE / DECELERATE move the desired speed by this
    lane_change_s: float = 1.0  # [s] a lane change occupies both lanes this long
    lane_change_gain: float = 0.5  # [m/s] of mean predicted speed a lane change must gain
    collision_margin: float = 1.0  # [m] bumper gap below which the look-ahead counts a collision
    reaction_s: float = 0.5  # [s] a vehicle brakes for one changing into its lane only after this
    crash_penalty: float = 100.0  # [m/s] subtracted from the score of a world with an own collision
    window_m: float = 120.0  # [m] vehicles within this distance (and two lanes) take part


@dataclass
class Traffic:
    """What a driver sees of the road, one entry per entity (vehicles, then stalled objects)."""

    x: np.ndarray  # [m] longitudinal position (centre)
    v: np.ndarray  # [m/s]
    lane: np.ndarray  # lane the entity is in
    target_lane: np.ndarray  # lane it is heading for (== lane when not changing)
    length: np.ndarray  # [m]
    static: np.ndarray  # bool: a stalled object
    n_lanes: int


@dataclass(frozen=True)
class Driver:
    """The deciding driver's own IDM parameters, desired speed and current target speed."""

    a: float
    b: float  # > 0
    s0: float  # [m] incl. length (highway-env DISTANCE_WANTED)
    T: float
    delta: float
    desired_speed: float
    target_speed: float


def action_plan(action: int, lane: int, n_lanes: int, v: float, target_speed: float, desired: float,
                p: GameParams) -> tuple[int, float] | None:
    """(target lane, desired speed) of a meta-action; None where it leaves the road."""
    if action == LEFT:
        return (lane - 1, target_speed) if lane > 0 else None
    if action == RIGHT:
        return (lane + 1, target_speed) if lane < n_lanes - 1 else None
    if action == ACCELERATE:
        return lane, max(min(v + p.speed_step, desired), target_speed)
    if action == DECELERATE:
        return lane, max(v - p.speed_step, 0.0)
    return lane, target_speed


def _rollout(p: GameParams, x, v, la, lb, length, static, params, decider) -> np.ndarray:
    """Score of each world (W,) for its decider: mean speed minus the penalty of an own collision.

    x, v, la (origin lane), lb (target lane), params (a, b, s0, T, delta, v0): (W, M); length,
    static: (M,); decider: (W,) column.  A lane change (la != lb) starts at time 0."""
    a_, b_, s0, tw, de, v0 = (np.ascontiguousarray(q, dtype=np.float64) for q in params)
    return _rollout_kernel(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(v, dtype=np.float64),
                           np.ascontiguousarray(la, dtype=np.int64), np.ascontiguousarray(lb, dtype=np.int64),
                           np.asarray(length, dtype=np.float64), np.asarray(static, dtype=np.bool_),
                           a_, b_, s0, tw, de, v0, np.asarray(decider, dtype=np.int64),
                           int(round(p.horizon_s / p.dt_s)), p.dt_s, p.lane_change_s, p.reaction_s,
                           p.collision_margin, p.crash_penalty)


@njit(cache=True)
def _changing(la, lb, w, i, t, lc_s):
    return la[w, i] != lb[w, i] and t < lc_s


@njit(cache=True)
def _rollout_kernel(x0, v0s, la, lb, length, static, a_, b_, s0, tw, de, vdes, decider, steps, dt, lc_s,
                    reaction_s, margin, penalty):
    n_w, m = x0.shape
    out = np.empty(n_w)
    x = np.empty(m)
    v = np.empty(m)
    acc = np.empty(m)
    for w in range(n_w):
        for i in range(m):
            x[i], v[i] = x0[w, i], v0s[w, i]
        d = decider[w]
        x_start = x[d]
        crashed = False
        for k in range(steps):
            t = k * dt
            seen = t >= reaction_s
            for i in range(m):  # IDM on the state at the start of the step
                acc[i] = 0.0
                if static[i]:
                    continue
                chi = _changing(la, lb, w, i, t, lc_s)
                gap, vf = np.inf, 0.0
                for j in range(m):
                    dx = x[j] - x[i]
                    if j == i or dx <= 0.0 or dx >= gap:
                        continue
                    chj = _changing(la, lb, w, j, t, lc_s)
                    # i follows j where j is seen in a lane i occupies; j entering a lane is seen there late
                    if ((lb[w, i] == lb[w, j] and (seen or not chj or chi))
                            or (chi and la[w, i] == lb[w, j] and (seen or not chj))
                            or (chj and lb[w, i] == la[w, j])
                            or (chi and chj and la[w, i] == la[w, j])):
                        gap, vf = dx, v[j]
                free = 1.0 - (max(v[i], 0.0) / max(vdes[w, i], 0.1)) ** de[w, i]
                inter = 0.0
                if gap < np.inf:
                    s_star = s0[w, i] + v[i] * tw[w, i] + v[i] * (v[i] - vf) / (2.0 * np.sqrt(a_[w, i] * b_[w, i]))
                    inter = (s_star / max(gap, 1e-3)) ** 2
                a = min(max(a_[w, i] * (free - inter), -ACC_MAX), ACC_MAX)
                acc[i] = max(a, -v[i] / dt)
            for i in range(m):
                v[i] = max(v[i] + acc[i] * dt, 0.0)
                x[i] += v[i] * dt
            if crashed:
                continue
            t1 = t + dt  # own collisions of the decider, in any lane it and the other occupy
            chd = _changing(la, lb, w, d, t1, lc_s)
            for j in range(m):
                if j == d or abs(x[j] - x[d]) >= (length[j] + length[d]) / 2 + margin:
                    continue
                chj = _changing(la, lb, w, j, t1, lc_s)
                if (lb[w, j] == lb[w, d] or (chd and lb[w, j] == la[w, d]) or (chj and la[w, j] == lb[w, d])
                        or (chj and chd and la[w, j] == la[w, d])):
                    crashed = True
                    break
        out[w] = (x[d] - x_start) / (steps * dt) - (penalty if crashed else 0.0)
    return out


def _worlds(sub: Traffic, plans: dict[int, tuple[int, float]], deciders: np.ndarray, targets: np.ndarray,
            speeds: np.ndarray, driver: Driver | None):
    """Arrays of one batch, a world per row: ``deciders[r]`` heads for lane ``targets[r]`` with desired speed
    ``speeds[r]``; the others follow ``plans`` (column -> (target lane, v0)) or level 0 (their lane, their
    speed held).  ``driver``: the own parameters of the deciders (else the nominal ``IDM``)."""
    w, m = len(deciders), len(sub.x)
    la = np.tile(sub.lane, (w, 1))
    lb = np.tile(sub.target_lane, (w, 1))
    v0 = np.tile(np.maximum(sub.v, 0.1), (w, 1))
    for c, (tl, vd) in plans.items():
        if tl != lb[0, c]:
            la[:, c], lb[:, c] = lb[:, c], tl
        v0[:, c] = vd
    r = np.arange(w)
    moves = targets != lb[r, deciders]
    la[r[moves], deciders[moves]] = lb[r[moves], deciders[moves]]
    lb[r, deciders] = targets
    v0[r, deciders] = speeds
    params = [np.full((w, m), IDM[k]) for k in ("a", "b", "s0", "T", "delta")] + [v0]
    if driver is not None:
        for arr, val in zip(params[:5], (driver.a, driver.b, driver.s0, driver.T, driver.delta)):
            arr[r, deciders] = val
    return np.tile(sub.x, (w, 1)), np.tile(sub.v, (w, 1)), la, lb, params


def local_columns(traffic: Traffic, ego: int, p: GameParams) -> np.ndarray:
    """Entities within ``window_m`` of ``ego`` and two lanes of its lane, ``ego`` first."""
    near = (np.abs(traffic.x - traffic.x[ego]) <= p.window_m) & (np.abs(traffic.lane - traffic.lane[ego]) <= 2)
    near[ego] = False
    return np.concatenate([[ego], np.flatnonzero(near)]).astype(int)


def _choose(scores: np.ndarray, actions: list[int], p: GameParams) -> int:
    """The best action; a lane change only where it beats keeping the lane by ``lane_change_gain``."""
    keep = [k for k, a in enumerate(actions) if a not in (LEFT, RIGHT)]
    best_keep = max(keep, key=lambda k: (scores[k], -PREFERENCE.index(actions[k])))
    best = max(range(len(actions)), key=lambda k: (scores[k], -PREFERENCE.index(actions[k])))
    if actions[best] in (LEFT, RIGHT) and scores[best] < scores[best_keep] + p.lane_change_gain:
        best = best_keep
    return actions[best]


def _candidates(traffic: Traffic, col: int, driver_speed: tuple[float, float], p: GameParams):
    target, desired = driver_speed
    out, acts = [], []
    for a in PREFERENCE:
        plan = action_plan(a, int(traffic.target_lane[col]), traffic.n_lanes, float(traffic.v[col]), target,
                           desired, p)
        if plan is not None:
            out.append(plan)
            acts.append(a)
    return acts, out


def decide(traffic: Traffic, ego: int, level: int, driver: Driver, p: GameParams = GameParams()) -> int:
    """The meta-action (``world.actions``) a level-``level`` driver in entity ``ego`` chooses."""
    if level < 1:
        raise ValueError(f"level {level}: a decision needs level >= 1 (level 0 is IDM/MOBIL)")
    cols = local_columns(traffic, ego, p)
    sub = Traffic(traffic.x[cols], traffic.v[cols], traffic.lane[cols], traffic.target_lane[cols],
                  traffic.length[cols], traffic.static[cols], traffic.n_lanes)
    plans = {} if level == 1 else _level1_plans(sub, p)
    acts, cands = _candidates(sub, 0, (driver.target_speed, driver.desired_speed), p)
    return _choose(_score(sub, p, plans, [(0, c) for c in cands], driver), acts, p)


def _score(sub: Traffic, p: GameParams, plans: dict, rows: list[tuple[int, tuple[int, float]]],
           driver: Driver | None) -> np.ndarray:
    """Scores of the worlds ``rows`` = [(decider, (target lane, v0))], one batch."""
    deciders = np.array([d for d, _ in rows], dtype=np.int64)
    targets = np.array([c[0] for _, c in rows], dtype=np.int64)
    speeds = np.array([c[1] for _, c in rows], dtype=float)
    x, v, la, lb, params = _worlds(sub, plans, deciders, targets, speeds, driver)
    return _rollout(p, x, v, la, lb, sub.length, sub.static, params, deciders)


def _level1_plans(sub: Traffic, p: GameParams) -> dict[int, tuple[int, float]]:
    """Each moving neighbour's level-1 choice (everybody else at level 0), as (target lane, v0); one batch.
    A neighbour's desired speed is unknown to the driver: taken as its speed plus one ``speed_step``."""
    options = []
    for c in range(1, len(sub.x)):
        if not sub.static[c]:
            vc = float(sub.v[c])
            options.append((c, *_candidates(sub, c, (max(vc, 0.1), max(vc + p.speed_step, 0.1)), p)))
    if not options:
        return {}
    scores = _score(sub, p, {}, [(c, cand) for c, _, cands in options for cand in cands], None)
    plans, k = {}, 0
    for c, acts, cands in options:
        plans[c] = cands[acts.index(_choose(scores[k:k + len(cands)], acts, p))]
        k += len(cands)
    return plans


def warm_up() -> None:
    """Load (or compile) the look-ahead kernel now, not at a driver's first decision: two cars in one lane."""
    two = Traffic(np.array([0.0, 30.0]), np.array([25.0, 20.0]), np.array([1, 1]), np.array([1, 1]),
                  np.full(2, 5.0), np.zeros(2, bool), 3)
    decide(two, 0, 2, Driver(**IDM_DEFAULTS, desired_speed=30.0, target_speed=25.0))
