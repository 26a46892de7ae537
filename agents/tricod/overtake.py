"""Overtaking as a platoon: to a faster adjacent lane with room for all of it, the leader first.

The FSM's S1 never changes lanes and S2's cohesion ranks the leader's lane changes last while
its lane is clear (``agents.tricod.reform``), so a platoon that catches up with a slow car
follows it at its pace, while the next lane flows faster (flow_oscillation, development seeds:
a platoon at 14 m/s with a lane at 21 m/s beside it).  A leader that changed alone would split
the platoon, and the reformation would call it back to its followers' lane.

``pace_lane`` finds a lane adjacent to the platoon's whose pace (``lane_pace``: the speed of the
nearest non-member within ``PACE_RANGE`` ahead of the leader in it, the speed limit if none, 0 for a
standing body; none counts above the LQR's cruise speed) beats its own by ``PACE_GAIN``, with room
beside the whole platoon: nobody in it from ``ROOM`` behind the tail to ``ROOM`` ahead of the
leader, the nearest car behind that stretch not closing on the tail within ``ROOM_TTC``, the
nearest ahead not slower than the leader within ``ROOM_TTC``.  The FSM reports such a scene as
``pace`` (not routine).  In S2 the leader ranks the change toward that lane first
(``reform.cohere_probs``) and the FSM keeps it as the lane to rejoin in (``pace_target``, for
``PACE_HOLD`` steps at most): the next tick the platoon is split, and the reformation brings the
followers over to the faster lane, where the room was, instead of calling the leader back.  The
shield judges every change as any proposal.
"""

from __future__ import annotations

import numpy as np

from agents.lqr import LQRConfig

PACE_RANGE = 150.0  # [m] a lane's pace: its nearest non-member this far ahead of the leader
PACE_GAIN = 3.0  # [m/s] an adjacent lane this much faster is worth the change
ROOM = 2.0  # [m] bumper gap kept free in the new lane behind the tail and ahead of the leader
ROOM_TTC = 4.0  # [s] ... and the cars beyond it not closing within this time
PACE_HOLD = 150  # [steps] the reformation keeps the new lane as its target this long at most (10 s at 15 Hz)
STANDING = 1.0  # [m/s] (agents.tricod.fsm.STANDING)
CRUISE_SPEED = LQRConfig().v_ref  # [m/s] the platoon's own pace in S1: no lane is faster than this for it


def _in_lane(scene, lane: int) -> np.ndarray:
    return (scene["lane"] == lane) | (scene["target_lane"] == lane)


def lane_pace(scene, lane: int, x_lead: float, others: np.ndarray) -> float:
    """The speed of the nearest of ``others`` in ``lane`` within ``PACE_RANGE`` ahead of ``x_lead`` (0 if it
    stands; the scene's speed limit if there is none)."""
    x = scene["x"]
    ahead = np.flatnonzero(others & _in_lane(scene, lane) & (x > x_lead) & (x < x_lead + PACE_RANGE))
    if not ahead.size:
        return float(scene.speed_limit)
    v = float(scene["speed"][ahead[np.argmin(x[ahead])]])
    return 0.0 if v < STANDING else v


def _room(scene, lane: int, lead: int, tail: int, others: np.ndarray) -> bool:
    """Nobody of ``others`` in ``lane`` beside the platoon (``ROOM`` either side), none closing in (``ROOM_TTC``)."""
    x, v, half = scene["x"], scene["speed"], scene["length"] / 2
    there = np.flatnonzero(others & _in_lane(scene, lane))
    front = x[there] - half[there]  # their rear ends
    back = x[there] + half[there]  # their front ends
    lo, hi = x[tail] - half[tail], x[lead] + half[lead]
    if ((back > lo - ROOM) & (front < hi + ROOM)).any():
        return False
    behind = there[back <= lo - ROOM]
    if behind.size:
        b = behind[np.argmax(x[behind])]
        if lo - (x[b] + half[b]) < ROOM + ROOM_TTC * max(0.0, v[b] - v[tail]):
            return False
    ahead = there[front >= hi + ROOM]
    if ahead.size:
        a = ahead[np.argmin(x[ahead])]
        if (x[a] - half[a]) - hi < ROOM + ROOM_TTC * max(0.0, v[lead] - v[a]):
            return False
    return True


def pace_lane(scene, rows: np.ndarray) -> int | None:
    """The adjacent lane the platoon (``rows``: its active members, all in one lane and not changing) overtakes
    in, or None: the faster of those that beat its own lane's pace by ``PACE_GAIN`` with room for it (the left
    one of equals); None also when the platoon's lane is blocked by a standing body."""
    x = scene["x"]
    order = rows[np.argsort(-x[rows], kind="stable")]
    lead, tail = order[0], order[-1]
    own = int(scene["lane"][lead])
    others = np.ones(scene.size, bool)
    others[rows] = False
    base = min(lane_pace(scene, own, x[lead], others), CRUISE_SPEED)
    if base < STANDING:  # blocked, not slow: the members make their own way round (reform._way_round)
        return None
    best, best_pace = None, base + PACE_GAIN
    for ln in (own - 1, own + 1):
        if 0 <= ln < scene.n_lanes:
            p = min(lane_pace(scene, ln, x[lead], others), CRUISE_SPEED)
            if p >= best_pace and (best is None or p > best_pace) and _room(scene, ln, lead, tail, others):
                best, best_pace = ln, p
    return best

