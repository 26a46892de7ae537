"""Twin-world safety projection (the paper's Algorithm 1), its exhaustive variant, the safety mask.

Priority mode: CAVs are assessed in order of safety priority p_i = -ln(headway_i / v_i)
+ sigma_i (small headway time first).  For CAV i the twin world simulates each of its
five actions (ranked by the DRL's probabilities, A_pro) with the CAVs assessed before it
held at their decisions and the others at their proposals.  The proposal stands if CAV
i's predicted trajectory is collision-free and its safety margin d_sm (the gap ahead,
and ahead/behind in the target lane while changing lanes, minimised over T_n steps)
stays at or above ``min_margin``; otherwise it is replaced by the alternative that
maximises min_k d_sm (ties: the more probable action).  Ours, beyond the paper: a second
pass re-assesses, in the same order, each CAV still below ``min_margin`` against the
decisions of all the others (a CAV assessed early judged its options against the
others' proposals; their replacements since may have opened a safe one for it).

Exhaustive mode: all 5^N joint actions; the chosen one maximises the platoon's minimum
margin, ties broken by the joint probability of the proposals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from world.actions import N_ACTIONS, all_joint_actions
from world.twin import TwinScene

MIN_MARGIN = 2.0  # [m] default safety-margin threshold
HEADWAY_CAP = 500.0  # [m] headway used when nothing is ahead


@dataclass
class Replacement:
    cav: int
    old: int
    new: int
    old_margin: float
    new_margin: float
    collided: bool


@dataclass
class ProjectionResult:
    actions: np.ndarray  # (N,) safe joint action (paper order)
    replaced: list[Replacement] = field(default_factory=list)
    order: list[int] = field(default_factory=list)  # CAVs by decreasing safety priority
    margins: np.ndarray | None = None  # (N,) predicted min margin of the chosen actions [m]
    trajectories: np.ndarray | None = None  # (steps, M', 2) of the chosen joint action
    rows: np.ndarray | None = None  # twin rows of the trajectories
    candidates: int = 0  # joint candidates simulated


def safety_priority(scene: TwinScene, rng: np.random.Generator | None = None, sigma: float = 1e-3) -> np.ndarray:
    """p_i = -ln(headway_i / v_i) + sigma_i for each CAV (higher = assessed first)."""
    rows = scene.cav_rows()
    p = np.full(len(rows), -np.inf)
    noise = rng.uniform(0, sigma, len(rows)) if rng is not None else np.zeros(len(rows))
    for k, r in enumerate(rows):
        if r < 0:
            continue
        hw = min(max(scene.headway(r), 0.1), HEADWAY_CAP)
        v = max(float(scene["speed"][r]), 0.1)
        p[k] = -np.log(hw / v) + noise[k]
    return p


def _ranked(probs: np.ndarray) -> np.ndarray:
    return np.argsort(-np.asarray(probs, dtype=float), axis=-1, kind="stable")


def project_priority(scene: TwinScene, probs: np.ndarray, steps: int = 15, min_margin: float = MIN_MARGIN,
                     rng: np.random.Generator | None = None, record: bool = False,
                     active: np.ndarray | None = None) -> ProjectionResult:
    """Algorithm 1. ``probs`` (N, 5): each CAV's action probabilities (paper order)."""
    probs = np.asarray(probs, dtype=float)
    n = probs.shape[0]
    ranked = _ranked(probs)
    joint = ranked[:, 0].copy()
    margins = np.full(n, np.inf)
    active = np.ones(n, bool) if active is None else np.asarray(active, bool)
    order = [int(k) for k in np.argsort(-safety_priority(scene, rng), kind="stable") if active[k]]
    res = ProjectionResult(actions=joint, order=order)

    def options(i: int):
        """CAV i's ranked actions simulated with the others at ``joint``: margins (-1 if colliding)."""
        cands = np.tile(joint, (N_ACTIONS, 1))
        cands[:, i] = ranked[i]
        margin, collided, _, _ = scene.predict(cands, steps)
        res.candidates += N_ACTIONS
        return np.where(collided[:, i], -1.0, margin[:, i]), bool(collided[0, i])

    def take(i: int, m_i: np.ndarray, collided0: bool, best: int) -> None:
        res.replaced = [r for r in res.replaced if r.cav != i]
        if best != 0:
            res.replaced.append(Replacement(i, int(ranked[i, 0]), int(ranked[i, best]), float(m_i[0]),
                                            float(m_i[best]), collided0))
        joint[i] = ranked[i, best]
        margins[i] = m_i[best]

    for i in order:
        m_i, collided0 = options(i)
        if not collided0 and m_i[0] >= min_margin:
            margins[i] = m_i[0]
            continue
        take(i, m_i, collided0, int(np.argmax(m_i)))  # first maximum = most probable among equals
    # a second look at the CAVs left below the threshold: a CAV assessed early judged its options
    # against the others' proposals, and their replacements since may have opened a safe one
    for i in order:
        if margins[i] >= min_margin:
            continue
        m_i, collided0 = options(i)
        best = int(np.argmax(m_i))
        if m_i[best] > margins[i] and ranked[i, best] != joint[i]:
            take(i, m_i, collided0, best)
    res.margins = margins
    if record:
        m, c, traj, rows = scene.predict(joint[None, :], steps, record=True)
        res.trajectories, res.rows = traj[0, :, :, :2], rows
    return res


def project_exhaustive(scene: TwinScene, probs: np.ndarray, steps: int = 15,
                       active: np.ndarray | None = None) -> ProjectionResult:
    """Search all 5^N joint actions for the one with the largest platoon minimum margin."""
    probs = np.asarray(probs, dtype=float)
    n = probs.shape[0]
    table = all_joint_actions(n)
    margin, collided, _, _ = scene.predict(table, steps)
    active = np.ones(n, bool) if active is None else np.asarray(active, bool)
    m = np.where(collided, -1.0, margin)[:, active]
    score = m.min(axis=1) if m.shape[1] else np.zeros(len(table))
    logp = np.log(np.clip(probs, 1e-12, None))
    joint_logp = logp[np.arange(n)[None, :], table][:, active].sum(axis=1) if active.any() else np.zeros(len(table))
    best_score = score.max()
    best = np.flatnonzero(score >= best_score - 1e-9)
    choice = best[np.argmax(joint_logp[best])]
    proposal = _ranked(probs)[:, 0]
    res = ProjectionResult(actions=table[choice].copy(), candidates=len(table))
    res.margins = np.where(collided[choice], -1.0, margin[choice])
    for k in range(n):
        if table[choice, k] != proposal[k]:
            res.replaced.append(Replacement(k, int(proposal[k]), int(table[choice, k]), float("nan"),
                                            float(res.margins[k]), False))
    return res


def safe_joint_exists(scene: TwinScene, steps: int = 15, min_margin: float = MIN_MARGIN,
                      active: np.ndarray | None = None) -> bool:
    n = scene.n_cavs
    table = all_joint_actions(n)
    margin, collided, _, _ = scene.predict(table, steps)
    active = np.ones(n, bool) if active is None else np.asarray(active, bool)
    ok = (~collided[:, active]) & (margin[:, active] >= min_margin)
    return bool(ok.all(axis=1).any())


def joint_is_safe(scene: TwinScene, joint: np.ndarray, steps: int = 15, min_margin: float = MIN_MARGIN,
                  active: np.ndarray | None = None) -> bool:
    margin, collided, _, _ = scene.predict(np.asarray(joint)[None, :], steps)
    active = np.ones(scene.n_cavs, bool) if active is None else np.asarray(active, bool)
    return bool(((~collided[0]) & (margin[0] >= min_margin))[active].all())


def safety_mask(scene: TwinScene, others: np.ndarray | None = None, steps: int = 15,
                min_margin: float = MIN_MARGIN) -> np.ndarray:
    """(N, 5) bool: which actions the twin world finds safe for each CAV (others at ``others``,
    default cruise).  A CAV with no safe action keeps its best-margin action(s) allowed."""
    n = scene.n_cavs
    base = np.full(n, 4, dtype=np.int64) if others is None else np.asarray(others, dtype=np.int64)
    cands = np.tile(base, (n * N_ACTIONS, 1))
    for i in range(n):
        cands[i * N_ACTIONS:(i + 1) * N_ACTIONS, i] = np.arange(N_ACTIONS)
    margin, collided, _, _ = scene.predict(cands, steps)
    mask = np.zeros((n, N_ACTIONS), dtype=bool)
    for i in range(n):
        sl = slice(i * N_ACTIONS, (i + 1) * N_ACTIONS)
        m_i = np.where(collided[sl, i], -1.0, margin[sl, i])
        mask[i] = m_i >= min_margin
        if not mask[i].any():
            mask[i] = m_i >= m_i.max() - 1e-9
    return mask
