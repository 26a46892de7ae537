"""Twin-world safety shield: the paper's Algorithm 1 made strict, its exhaustive variant, the mask.

A candidate action of CAV i is *safe* when the twin world, run T_n steps ahead, shows
no collision of i and keeps i's shield margin (``world.shield``: the gap to stop if the
vehicle ahead in any lane i's body overlaps brakes at its hardest, and, while changing
lanes, the gap the vehicle behind in the target lane needs) at or above zero at every
step, without taking any other CAV that was safe below zero.

Priority mode: CAVs in order of safety priority p_i = -ln(headway_i / v_i) + sigma_i.
CAV i's options are its five meta-actions ranked by the DRL's probabilities (A_pro),
then the emergency brake (``BRAKE``), each simulated with the other CAVs at their current
joint action.  The choice is strict:

1. the most probable safe option that does not abort a lane change;
2. else a safe abort of the lane change under way;
3. else the emergency brake (in-lane braking before any swerve) if it is collision-free;
4. else the collision-free option with the largest margin; else the emergency brake.

Lane-change discipline: a CAV whose change is under way (more than ``lane_change_done``
from its target lane's centre) is committed to it: the action that would re-target a
further lane is never taken, the one back is an abort (tier 2); starting a change while
another CAV's change is under way or chosen must leave every other CAV safe (the shield's
proof that the joint change is safe).  A second pass re-assesses, in the same order, every
CAV that is not safe under the final joint action (a CAV assessed early judged its options
against the others' proposals; their replacements since may have opened a safe option, or
closed its own).

Exhaustive mode: all 6^N joint actions; the most probable all-safe one, else the fewest
collisions, then the fewest unsafe CAVs not braking, then the largest minimum margin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from world.actions import (
    BRAKE,
    LEFT,
    N_ACTIONS,
    RIGHT,
    SHIELD_ACTIONS,
    all_joint_actions,
)
from world.shield import ShieldConfig
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV

HEADWAY_CAP = 500.0  # [m] headway used when nothing is ahead
LOG_P_MIN = np.log(1e-12)  # log-probability of the shield's own BRAKE in exhaustive mode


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
    actions: np.ndarray  # (N,) safe joint action (paper order; BRAKE = the emergency brake)
    replaced: list[Replacement] = field(default_factory=list)
    order: list[int] = field(default_factory=list)  # CAVs by decreasing safety priority
    margins: np.ndarray | None = None  # (N,) predicted min margin of the chosen actions [m]
    safe: np.ndarray | None = None  # (N,) the chosen action of each CAV is safe
    trajectories: np.ndarray | None = None  # (steps, M', 2) of the chosen joint action
    rows: np.ndarray | None = None  # twin rows of the trajectories
    candidates: int = 0  # joint candidates simulated


PRIORITY_SIGMA = 1e-3  # the priorities' noise: uniform in [0, sigma) (ties broken at random)


def lane_changes(scene: TwinScene, shield: ShieldConfig) -> np.ndarray:
    """(N,) direction of each CAV's lane change under way: +1 toward RIGHT, -1 toward LEFT, 0 none (once per scene
    and setting: ``TwinScene.memo``)."""
    return scene.memo(("lane_changes", shield.lane_change_discipline, shield.lane_change_done),
                      lambda: _lane_changes(scene, shield))


def _lane_changes(scene: TwinScene, shield: ShieldConfig) -> np.ndarray:
    out = np.zeros(scene.n_cavs, dtype=np.int64)
    if not shield.lane_change_discipline:
        return out
    rows = scene.cav_rows()
    k = np.flatnonzero(rows >= 0)
    k = k[scene["kind"][rows[k]] == KIND_CAV]
    off = scene["target_lane"][rows[k]] * scene.lane_width - scene["y"][rows[k]]
    out[k] = np.where(np.abs(off) <= shield.lane_change_done, 0, np.sign(off)).astype(np.int64)
    return out


def _lateral(a) -> bool:
    return a == LEFT or a == RIGHT


def _same_dir(a: int, d: int) -> bool:
    return (a == RIGHT and d > 0) or (a == LEFT and d < 0)


def safety_priority(scene: TwinScene, rng: np.random.Generator | None = None, sigma: float = PRIORITY_SIGMA) -> np.ndarray:
    """p_i = -ln(headway_i / v_i) + sigma_i for each CAV (higher = assessed first)."""
    rows = scene.cav_rows()
    p = np.full(len(rows), -np.inf)
    noise = rng.uniform(0, sigma, len(rows)) if rng is not None else np.zeros(len(rows))
    k = np.flatnonzero(rows >= 0)
    hw = np.minimum(np.maximum(scene.headways(rows[k]), 0.1), HEADWAY_CAP)
    v = np.maximum(scene["speed"][rows[k]], 0.1)
    p[k] = -np.log(hw / v) + noise[k]
    return p


def priority_order(scene: TwinScene, active: np.ndarray, rng: np.random.Generator | None = None,
                   seed=None, sigma: float = PRIORITY_SIGMA) -> list[int]:
    """The active CAVs by decreasing ``safety_priority``.  With ``seed`` (the entropy of
    ``np.random.default_rng``) instead of ``rng``, the noise is drawn only where it can change the order:
    when two priorities lie within 2 sigma of each other (the order is the same as with it drawn)."""
    if rng is None and seed is not None:
        p = seeded_priorities(scene, seed, sigma)
    else:
        p = safety_priority(scene, rng, sigma)
    return [int(k) for k in np.argsort(-p, kind="stable") if active[k]]


def seeded_priorities(scene: TwinScene, seed, sigma: float = PRIORITY_SIGMA) -> np.ndarray:
    """``safety_priority`` with the noise of ``np.random.default_rng(seed)``, drawn only when two finite
    priorities lie within 2 sigma of each other (else it cannot change the order); once per scene and seed."""
    return scene.memo(("priorities", sigma, tuple(np.atleast_1d(seed).tolist())),
                      lambda: _seeded_priorities(scene, seed, sigma))


def _seeded_priorities(scene: TwinScene, seed, sigma: float) -> np.ndarray:
    p = safety_priority(scene)
    finite = np.sort(p[np.isfinite(p)])
    if len(finite) > 1 and np.diff(finite).min() <= 2 * sigma:
        p = p + np.random.default_rng(seed).uniform(0, sigma, len(p))
    return p


def prepare_priority(scene: TwinScene, steps: int = 15, *, shield: ShieldConfig, seed=None) -> None:
    """What ``project_priority`` computes from the scene (and ``seed``) alone, ahead of the proposals: the
    simulated rows and the kernel's arguments, the lane changes under way, the safety priorities."""
    scene.prepare(steps)
    lane_changes(scene, shield)
    if seed is not None:
        seeded_priorities(scene, seed)


def _ranked(probs: np.ndarray) -> np.ndarray:
    return np.argsort(-np.asarray(probs, dtype=float), axis=-1, kind="stable")


class _JointMemo:
    """Each joint action of one decision simulated once: the kernel runs every candidate on its own from the
    scene, so a row's margins do not depend on the batch it was simulated in (results equal to the digit)."""

    def __init__(self, scene: TwinScene, steps: int, shield: ShieldConfig):
        self.scene, self.steps, self.shield = scene, steps, shield
        self.known: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def __call__(self, cands: np.ndarray):
        """margin, collided, ok (B, N) of the joint actions ``cands`` (B, N)."""
        keys = [c.tobytes() for c in np.ascontiguousarray(cands, dtype=np.int64)]
        new = [k for k in dict.fromkeys(keys) if k not in self.known]
        if new:
            joint = np.array([np.frombuffer(k, dtype=np.int64) for k in new])
            margin, collided, _, _ = self.scene.predict(joint, self.steps, shield=self.shield)
            self.known.update(zip(new, zip(margin, collided)))
        margin = np.array([self.known[k][0] for k in keys])
        collided = np.array([self.known[k][1] for k in keys])
        return margin, collided, (~collided) & (margin >= 0.0)


def project_priority(scene: TwinScene, probs: np.ndarray, steps: int = 15, *, shield: ShieldConfig,
                     rng: np.random.Generator | None = None,
                     record: bool = False, active: np.ndarray | None = None, lazy: bool = True,
                     seed=None) -> ProjectionResult:
    """The strict Algorithm 1 (module docstring). ``probs`` (N, 5): action probabilities (paper order).

    ``lazy`` (the default): the compiled search (``TwinScene.priority_search``), which simulates a CAV's
    other options only when its most probable feasible one is not safe, and each joint action once;
    ``lazy=False``: the readable version below, every option of every assessed CAV simulated.  Both choose
    the same (``tests/world/test_twin.py``): that option is the first of tier 1 whenever it is in it."""
    probs = np.asarray(probs, dtype=float)
    n = probs.shape[0]
    active = np.ones(n, bool) if active is None else np.asarray(active, bool)
    changing = lane_changes(scene, shield)
    opts = np.concatenate([_ranked(probs), np.full((n, 1), BRAKE)], axis=1)  # (N, 6) options in rank order
    ch = changing[:, None]
    same_dir = ((opts == RIGHT) & (ch > 0)) | ((opts == LEFT) & (ch < 0))
    feasible = ~same_dir & ((opts != BRAKE) | shield.emergency_brake)
    order = priority_order(scene, active, rng, seed)
    res = ProjectionResult(actions=np.zeros(n, dtype=np.int64), order=order)
    if lazy:
        joint, first_margin, margin, collided, res.candidates = scene.priority_search(
            opts, feasible, changing, active, order, steps, shield=shield)
        first = {i: float(first_margin[i]) for i in order}
    else:
        joint, first, (margin, collided), res.candidates = _search_readable(scene, opts, feasible, changing, active,
                                                                            order, steps, shield)
    res.actions = joint
    if record:  # its trajectories
        _, _, traj, res.rows = scene.predict(joint[None, :], steps, record=True, shield=shield)
        res.trajectories = traj[0, :, :, :2]
    for i in order:
        if joint[i] != opts[i, 0]:
            res.replaced.append(Replacement(i, int(opts[i, 0]), int(joint[i]), first[i], float(margin[i]),
                                            bool(collided[i])))
    res.margins = np.where(collided, -1.0, margin)
    res.safe = (~collided) & (margin >= 0.0) & active
    return res


def _search_readable(scene: TwinScene, opts: np.ndarray, feasible: np.ndarray, changing: np.ndarray,
                     active: np.ndarray, order: list[int], steps: int, shield: ShieldConfig):
    """``project_priority``'s search with every option simulated: (joint action, {CAV: its first-ranked option's
    margin against the proposals}, (margin, collided) of the joint, joints simulated)."""
    n = len(opts)
    proposal = np.array([opts[i][feasible[i]][0] for i in range(n)])
    joint = proposal.copy()
    predict = _JointMemo(scene, steps, shield)
    first: dict[int, float] = {}

    def assess(i: int) -> int:
        """CAV i's choice against the others at ``joint``."""
        cands = np.tile(joint, (SHIELD_ACTIONS, 1))
        cands[:, i] = opts[i]
        margin, collided, ok = predict(cands)
        first.setdefault(i, float(np.where(collided[0, i], -1.0, margin[0, i])))  # the proposal's margin
        others = active.copy()
        others[i] = False
        keep = others & ok[int(np.flatnonzero(opts[i] == joint[i])[0])]  # other CAVs that are safe now stay safe
        starting = np.array([_lateral(a) and changing[i] == 0 for a in opts[i]])
        busy = any(changing[j] != 0 or (_lateral(joint[j]) and changing[j] == 0) for j in np.flatnonzero(others))
        abort = np.array([_lateral(a) and changing[i] != 0 for a in opts[i]])
        safe = feasible[i] & ok[:, i] & ok[:, keep].all(axis=1)
        if busy and shield.lane_change_discipline:  # a second change at once: only if all others stay safe
            safe &= ~starting | ok[:, others].all(axis=1)
        free = feasible[i] & ~collided[:, i]
        for tier in (safe & ~abort, safe):
            if tier.any():
                return int(opts[i, int(np.argmax(tier))])
        if free[-1] or not free.any():  # BRAKE is the last option
            return BRAKE if shield.emergency_brake else int(opts[i, int(np.argmax(margin[:-1, i]))])
        return int(opts[i, int(np.argmax(np.where(free, margin[:, i], -np.inf)))])

    for i in order:
        joint[i] = assess(i)
    _, _, ok = predict(joint[None, :])
    for i in order:  # second pass: every CAV not safe, or not at its proposal, under the final joint action
        if not ok[0, i] or joint[i] != proposal[i]:
            joint[i] = assess(i)
    margin, collided, _ = predict(joint[None, :])  # the final joint
    return joint, first, (margin[0], collided[0]), len(predict.known)


def project_exhaustive(scene: TwinScene, probs: np.ndarray, steps: int = 15, *, shield: ShieldConfig,
                       active: np.ndarray | None = None) -> ProjectionResult:
    """All 6^N joint actions; the order of choice is in the module docstring."""
    probs = np.asarray(probs, dtype=float)
    n = probs.shape[0]
    active = np.ones(n, bool) if active is None else np.asarray(active, bool)
    changing = lane_changes(scene, shield)
    table = all_joint_actions(n, SHIELD_ACTIONS)
    margin, collided, _, _ = scene.predict(table, steps, shield=shield)
    feasible = ~((table == RIGHT) & (changing > 0) | (table == LEFT) & (changing < 0))
    feasible &= (table != BRAKE) | shield.emergency_brake
    ok = feasible & ~collided & (margin >= 0.0)
    logp = np.log(np.clip(np.concatenate([probs, np.zeros((n, 1))], axis=1), 1e-12, None))
    logp[:, BRAKE] = LOG_P_MIN
    joint_logp = logp[np.arange(n)[None, :], table][:, active].sum(axis=1)
    m = np.where(collided, -1.0, margin)[:, active]
    unsafe = (~ok[:, active]).any(axis=1)
    worst = m.min(axis=1) if m.shape[1] else np.zeros(len(table))
    key = (  # np.lexsort: the last key sorts first
        -joint_logp,
        np.where(unsafe, -worst, 0.0),  # among all-safe joints the margin does not matter
        (~ok[:, active] & (table[:, active] != BRAKE)).sum(axis=1),  # unsafe and not braking
        (collided[:, active] | ~feasible[:, active]).sum(axis=1),  # collisions
        unsafe,
    )
    choice = int(np.lexsort(key)[0])
    proposal = _ranked(probs)[:, 0]
    res = ProjectionResult(actions=table[choice].copy(), candidates=len(table))
    res.margins = np.where(collided[choice], -1.0, margin[choice])
    res.safe = ok[choice] & active
    for k in range(n):
        if table[choice, k] != proposal[k]:
            res.replaced.append(Replacement(k, int(proposal[k]), int(table[choice, k]), float("nan"),
                                            float(res.margins[k]), not ok[choice, k]))
    return res


def safe_joint_exists(scene: TwinScene, steps: int = 15, *, shield: ShieldConfig,
                      active: np.ndarray | None = None) -> bool:
    """Some joint of the five meta-actions is safe for every (active) CAV."""
    table = all_joint_actions(scene.n_cavs, SHIELD_ACTIONS)
    table = table[(table < N_ACTIONS).all(axis=1)]
    margin, collided, _, _ = scene.predict(table, steps, shield=shield)
    active = np.ones(scene.n_cavs, bool) if active is None else np.asarray(active, bool)
    ok = (~collided[:, active]) & (margin[:, active] >= 0.0)
    return bool(ok.all(axis=1).any())


def joint_is_safe(scene: TwinScene, joint: np.ndarray, steps: int = 15, *, shield: ShieldConfig,
                  active: np.ndarray | None = None) -> bool:
    margin, collided, _, _ = scene.predict(np.asarray(joint)[None, :], steps, shield=shield)
    active = np.ones(scene.n_cavs, bool) if active is None else np.asarray(active, bool)
    return bool(((~collided[0]) & (margin[0] >= 0.0))[active].all())


def safety_mask(scene: TwinScene, others: np.ndarray | None = None, steps: int = 15,
                *, shield: ShieldConfig) -> np.ndarray:
    """(N, 5) bool: which meta-actions the shield finds safe for each CAV (others at ``others``,
    default cruise; a lane change under way is never re-targeted).  A CAV with no safe action
    keeps its best-margin action(s) allowed."""
    n = scene.n_cavs
    base = np.full(n, 4, dtype=np.int64) if others is None else np.asarray(others, dtype=np.int64)
    changing = lane_changes(scene, shield)
    cands = np.tile(base, (n * N_ACTIONS, 1))
    for i in range(n):
        cands[i * N_ACTIONS:(i + 1) * N_ACTIONS, i] = np.arange(N_ACTIONS)
    margin, collided, _, _ = scene.predict(cands, steps, shield=shield)
    mask = np.zeros((n, N_ACTIONS), dtype=bool)
    for i in range(n):
        sl = slice(i * N_ACTIONS, (i + 1) * N_ACTIONS)
        feasible = np.array([not _same_dir(a, changing[i]) for a in range(N_ACTIONS)])
        m_i = np.where(collided[sl, i] | ~feasible, -np.inf, margin[sl, i])
        mask[i] = m_i >= 0.0
        if not mask[i].any():
            mask[i] = m_i >= m_i.max() - 1e-9
    return mask
