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
batch of arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, RIGHT

ACC_MAX = 6.0  # [m/s^2] highway-env IDMVehicle.ACC_MAX: the clip of every HDV's acceleration
IDM = {"a": 3.0, "b": 5.0, "s0": 10.0, "T": 1.5, "delta": 4.0}  # highway-env IDMVehicle defaults (s0 incl. length)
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
    x, v = x.copy(), v.copy()
    a_, b_, s0, tw, de, v0 = params
    w_idx = np.arange(x.shape[0])
    steps = int(round(p.horizon_s / p.dt_s))
    moving = ~static[None, :]
    half = length / 2
    reach = half[:, None] + half[None, :] + p.collision_margin  # (M, M)
    x_start = x[w_idx, decider]
    crashed = np.zeros(x.shape[0], dtype=bool)
    eye = np.eye(x.shape[1], dtype=bool)
    sqrt_ab = np.sqrt(a_ * b_)
    for k in range(steps):
        t = k * p.dt_s
        ch = (la != lb) & (t < p.lane_change_s)
        # i follows j where j is seen in a lane i occupies; j entering a lane is seen there after reaction_s
        seen = t >= p.reaction_s
        share = (lb[:, :, None] == lb[:, None, :]) & (seen | ~ch[:, None, :] | ch[:, :, None]) \
            | (ch[:, :, None] & (la[:, :, None] == lb[:, None, :]) & (seen | ~ch[:, None, :])) \
            | (ch[:, None, :] & (lb[:, :, None] == la[:, None, :])) \
            | (ch[:, :, None] & ch[:, None, :] & (la[:, :, None] == la[:, None, :]))
        share &= ~eye
        dx = x[:, None, :] - x[:, :, None]  # [w, i, j] = x_j - x_i
        gaps = np.where(share & (dx > 0), dx, np.inf)
        front = np.argmin(gaps, axis=2)
        d = np.take_along_axis(gaps, front[:, :, None], axis=2)[:, :, 0]
        vf = np.take_along_axis(v, front, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            s_star = s0 + v * tw + v * (v - vf) / (2 * sqrt_ab)
            inter = np.where(np.isfinite(d), (s_star / np.maximum(d, 1e-3)) ** 2, 0.0)
            free = 1.0 - (np.maximum(v, 0.0) / np.maximum(v0, 0.1)) ** de
        acc = np.clip(a_ * (free - inter), -ACC_MAX, ACC_MAX)
        acc = np.maximum(acc, -v / p.dt_s)
        acc = np.where(moving, acc, 0.0)
        v = np.maximum(v + acc * p.dt_s, 0.0)
        x = x + v * p.dt_s
        # own collisions of each world's decider
        ch = (la != lb) & (t + p.dt_s < p.lane_change_s)
        dd = decider
        xd, lbd, lad, chd = x[w_idx, dd], lb[w_idx, dd], la[w_idx, dd], ch[w_idx, dd]
        sh = (lb == lbd[:, None]) | (chd[:, None] & (lb == lad[:, None])) | (ch & (la == lbd[:, None])) \
            | (ch & chd[:, None] & (la == lad[:, None]))
        sh[w_idx, dd] = False
        close = np.abs(x - xd[:, None]) < reach[dd]
        crashed |= (sh & close).any(axis=1)
    progress = (x[w_idx, decider] - x_start) / p.horizon_s
    return progress - p.crash_penalty * crashed


def _worlds(traffic: Traffic, cols: np.ndarray, p: GameParams, plans: dict[int, tuple[int, float]],
            decider: int, driver: Driver, candidates: list[tuple[int, float]]):
    """Arrays of one batch: a world per candidate (target lane, v0) of ``decider``; the others follow
    ``plans`` (column -> (target lane, v0)) or level 0."""
    m = len(cols)
    w = len(candidates)
    v = traffic.v[cols]
    la = np.tile(traffic.lane[cols], (w, 1))
    lb = np.tile(traffic.target_lane[cols], (w, 1))
    v0 = np.tile(np.maximum(v, 0.1), (w, 1))  # level 0: holds its speed
    for c, (tl, vd) in plans.items():
        if tl != lb[0, c]:
            la[:, c], lb[:, c] = lb[:, c], tl
        v0[:, c] = vd
    for k, (tl, vd) in enumerate(candidates):
        if tl != lb[k, decider]:
            la[k, decider], lb[k, decider] = lb[k, decider], tl
        v0[k, decider] = vd
    params = [np.full((w, m), IDM[k]) for k in ("a", "b", "s0", "T", "delta")] + [v0]
    if driver is not None:
        for arr, val in zip(params[:5], (driver.a, driver.b, driver.s0, driver.T, driver.delta)):
            arr[:, decider] = val
    return np.tile(traffic.x[cols], (w, 1)), np.tile(v, (w, 1)), la, lb, params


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
    local = np.arange(len(cols))
    plans = {} if level == 1 else _level1_plans(sub, local, p)
    acts, cands = _candidates(sub, 0, (driver.target_speed, driver.desired_speed), p)
    x, v, la, lb, params = _worlds(sub, local, p, plans, 0, driver, cands)
    scores = _rollout(p, x, v, la, lb, sub.length, sub.static, params, np.zeros(len(cands), dtype=int))
    return _choose(scores, acts, p)


def _level1_plans(sub: Traffic, local: np.ndarray, p: GameParams) -> dict[int, tuple[int, float]]:
    """Each moving neighbour's level-1 choice (everybody else at level 0), as (target lane, v0); one batch."""
    blocks = []
    for c in range(1, len(local)):
        if sub.static[c]:
            continue
        vc = float(sub.v[c])
        acts, cands = _candidates(sub, c, (max(vc, 0.1), max(vc + p.speed_step, 0.1)), p)
        x, v, la, lb, params = _worlds(sub, local, p, {}, c, None, cands)
        blocks.append((c, acts, cands, x, v, la, lb, params))
    if not blocks:
        return {}
    cat = lambda i: np.concatenate([b[i] for b in blocks])  # noqa: E731
    params = [np.concatenate([b[7][k] for b in blocks]) for k in range(6)]
    decider = np.concatenate([np.full(len(b[2]), b[0]) for b in blocks])
    scores = _rollout(p, cat(3), cat(4), cat(5), cat(6), sub.length, sub.static, params, decider)
    plans, k = {}, 0
    for c, acts, cands, *_ in blocks:
        a = _choose(scores[k:k + len(cands)], acts, p)
        plans[c] = cands[acts.index(a)]
        k += len(cands)
    return plans
