"""Reformation: proposals that bring a split platoon back into one lane, closed up.

The paper leaves reformation to the DRL layer; our trained actors rarely rejoin (docs/formation.md).
While the FSM is in S2 only because the platoon itself is split over lanes or spread out
(``PlatoonFSM.threat`` is ``split`` or ``spread``) and the leader's lane ahead is clear (by
the FSM's hold thresholds), the coordinator projects these proposals instead of the actors':
the leader cruises; a member in another lane asks to change one lane toward the leader's,
else to hold its speed (speeds differ from the traffic's, so a gap comes), else to fall
back; a member in the leader's lane holds it, closing up when beyond the FSM's join gap.
The shield judges them as any proposal; once all members share the lane within the join
gap, the scene is routine and S1's LQR closes the gaps.
"""

from __future__ import annotations

import numpy as np

from agents.fsm import PlatoonFSM, platoon_rows
from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, N_ACTIONS, RIGHT
from world.twin import TwinScene


def _probs(order: tuple[int, ...]) -> np.ndarray:
    p = np.zeros(N_ACTIONS)
    weights = (0.70, 0.15, 0.10, 0.03, 0.02)
    for a, w in zip(order + tuple(a for a in range(N_ACTIONS) if a not in order), weights):
        p[a] = w
    return p


def rejoin_probs(scene: TwinScene, fsm: PlatoonFSM) -> np.ndarray | None:
    """(N, 5) proposals of the reformation, or None when the scene does not call for it."""
    if fsm.last_threat not in ("split", "spread"):
        return None
    x, cav = scene["x"], scene.cav_rows()
    rows = platoon_rows(scene)
    if rows.size < 2:
        return None
    lead = rows[np.argmax(x[rows])]
    others = np.ones(scene.size, bool)
    others[rows] = False
    if not fsm.clear_ahead(scene, lead, others, hold=True):
        return None
    pl = int(scene["lane"][lead])
    lanes = scene["target_lane"]  # where each member is, or is going
    order = rows[np.argsort(-x[rows], kind="stable")]
    half = scene["length"] / 2
    probs = np.tile(_probs((CRUISE, DECELERATE, ACCELERATE)), (len(cav), 1))
    for i, r in enumerate(cav):
        if r not in rows or r == lead:
            continue
        if lanes[r] != pl:
            toward = LEFT if lanes[r] > pl else RIGHT  # lanes are numbered from the left
            probs[i] = _probs((toward, CRUISE, DECELERATE))
            continue
        k = int(np.flatnonzero(order == r)[0])
        pred = order[k - 1]
        if x[pred] - x[r] - half[pred] - half[r] > fsm.join_gap:
            probs[i] = _probs((ACCELERATE, CRUISE, DECELERATE))
    return probs
