"""Cohesion and reformation: proposals that keep a platoon in one lane, or bring it back, closed up.

The paper leaves both to the DRL layer; our trained actors split the platoon over lanes and
rarely rejoin (docs/formation.md).  Two re-rankings of the proposals, both judged by the
shield as any proposal (so a member still swerves when nothing else is safe):

* ``rejoin_probs`` (reformation), while the FSM is in S2 only because the platoon itself is
  split over lanes or spread out (``PlatoonFSM.threat`` is ``split`` or ``spread``) and the
  lane to rejoin in is clear ahead by the FSM's hold thresholds: the lane most members are in
  (or, if that is not clear, the leader's). A member in another lane asks to change one lane toward
  it, dropping back first when a vehicle there is beside it or slower just ahead (its slot is behind
  it), but not behind a mate that drops back for it, and speeding up to the lane's flow from a crawl
  (``_lags_lane``) unless an obstacle stands in its own lane ahead; a member in that lane with a
  merging member beside or just ahead drops back to open the gap, however slow the merging one is
  (and, for one stuck behind an obstacle, the Decider does not override that with the LQR:
  ``holds``); a merging member whose own lane is blocked by an obstacle ranks the changes into the
  other free lanes next (``_free_lanes``: it passes the obstacle there rather than queue behind it);
  a member with an obstacle (a stalled object, a broken-down or crashed car) between it and the
  platoon's front in that lane passes the obstacle first in the nearest lane free up to it
  (``_detour``); the leader waits
  (decelerates) for a member falling behind, down to ``WAIT_MIN_SPEED``, but not within
  ``PASS_BEFORE_WAIT`` past a hazard still ahead of that member (``_near_hazard``: there it
  drives on, accelerating up to ``DRIVE_ON_SPEED``, clear of where the others merge); a member beyond the
  join gap closes up; the others cruise, but one that would cruise slower than ``WAIT_MIN_SPEED`` with its
  way ahead clear accelerates (``_starts``: a platoon halted in a wave starts again).
* ``cohere_probs`` (cohesion), in every other S2 tick: the actors' proposals with the
  followers' lane changes away from the leader's lane ranked last and the change toward it
  first; the leader's lane changes ranked last while its lane is clear ahead (it changes lanes
  for a reason, not for speed, so that the followers need not chase it), and its ACCELERATE
  while its nearest mate is more than ``LEADER_RUNS_AWAY`` behind; and every member whose lane is blocked by
  an obstacle within the FSM's ``blocked_range`` ranks the change toward the nearest lane free of standing
  bodies (the obstacle, cars queued behind it) first, while it still moves at speed (``_way_round``): one
  that queues behind the accident stops, and a car at a standstill can change lanes only into a gap the
  size of the free lane's stopping distance.

Once all members share the lane within the join gap, the scene is routine and S1's LQR closes
the gaps.
"""

from __future__ import annotations

import numpy as np

from agents.tricod.fsm import PlatoonFSM, askew, platoon_rows
from agents.tricod.overtake import PACE_HOLD, pace_lane
from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, N_ACTIONS, RIGHT
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_BROKEN, KIND_STATIC

LEADER_RUNS_AWAY = 16.0  # [m] in S2 the leader ranks ACCELERATE last while its nearest mate is this far behind
PASS_BEFORE_WAIT = 30.0  # [m] the leader waits for a member only this far past any hazard between them
DRIVE_ON_SPEED = 15.0  # [m/s] ... and drives on, up to this speed, until it is that far past
WAIT_MIN_SPEED = 5.0  # [m/s] the leader waits for the platoon down to this speed (a step of the speed targets)
MERGE_LAG = 3.0  # [m/s] a merging member this much slower than the lane it merges into speeds up


def _probs(order: tuple[int, ...]) -> np.ndarray:
    p = np.zeros(N_ACTIONS)
    order = tuple(dict.fromkeys(order))  # first mention ranks
    weights = (0.70, 0.15, 0.10, 0.03, 0.02)
    for a, w in zip(order + tuple(a for a in range(N_ACTIONS) if a not in order), weights):
        p[a] = w
    return p


def rejoin_lane(scene: TwinScene, fsm: PlatoonFSM, order: np.ndarray, others: np.ndarray) -> int | None:
    """The lane the platoon rejoins in: the lane most members are in (or going to), if its front
    member's way ahead is clear by the FSM's hold thresholds, else the leader's, if clear; else None."""
    lanes, lead = scene["target_lane"], order[0]
    counts = {int(ln): int((lanes[order] == ln).sum()) for ln in lanes[order]}
    best = max(counts, key=lambda ln: (counts[ln], ln == lanes[lead]))
    candidates = [best] + ([int(lanes[lead])] if best != lanes[lead] else [])
    if fsm.pace_target in counts:  # an overtaking platoon rejoins in the faster lane its leader went to
        candidates = [fsm.pace_target] + [ln for ln in candidates if ln != fsm.pace_target]
    for ln in candidates:
        front = order[lanes[order] == ln][0]
        if fsm.clear_ahead(scene, front, others, hold=True):
            return ln
    return None


def _slot_behind(scene: TwinScene, row: int, lane: int, within: float, mates: np.ndarray) -> bool:
    """The nearest vehicle in ``lane`` ahead of (or beside) ``row`` is within ``within`` and slower, or
    beside it at its speed: the member falls back behind it to find its slot; not behind one of ``mates`` that
    drops back to open the gap for it (``_opens_gap``: were both to yield, both would halt side by side)."""
    x, v, half = scene["x"], scene["speed"], scene["length"] / 2
    there = (scene["lane"] == lane) | (scene["target_lane"] == lane)
    there[row] = False
    ahead = np.flatnonzero(there & (x + half > x[row] - half[row]))
    if not ahead.size:
        return False
    j = ahead[np.argmin(x[ahead])]
    if j in mates and _opens_gap(scene, j, np.array([row]), within):
        return False
    gap = x[j] - x[row] - half[j] - half[row]
    return bool(gap < within and (v[j] < v[row] - 1.0 or (gap < 0.0 and v[j] < v[row] + 1.0)))


def _lags_lane(scene: TwinScene, row: int, lane: int, within: float) -> bool:
    """The nearest vehicle in ``lane`` behind (or beside) ``row``, within ``within``, is faster by more than
    ``MERGE_LAG`` and ``row``'s own way ahead is open (its nearest vehicle ahead moving, more than a second away at
    the faster speed): the member speeds up to the flow it merges into (at a crawl no gap there is ever safe
    for it: TA seed 7261, development, one crawled at 5 m/s for 9 s beside a lane at 20 m/s)."""
    x, v, half = scene["x"], scene["speed"], scene["length"] / 2
    there = (scene["lane"] == lane) | (scene["target_lane"] == lane)
    there[row] = False
    behind = np.flatnonzero(there & (x <= x[row] + half[row]) & (x > x[row] - within))
    if not behind.size:
        return False
    b = behind[np.argmax(x[behind])]
    if v[b] <= v[row] + MERGE_LAG:
        return False
    j = scene.ahead_row(row)
    return j < 0 or (v[j] >= 1.0 and scene.headway(row) > v[b])


def _opens_gap(scene: TwinScene, row: int, mergers: np.ndarray, within: float) -> bool:
    """A member about to merge is beside or just ahead of ``row`` (within ``within``, before the vehicle
    ahead of ``row``): ``row`` drops back to open the gap (also behind a slower one: one stuck in a blocked
    lane merges only into a gap that its mate holds open)."""
    x = scene["x"]
    dx = x[mergers] - x[row]
    ahead = scene.ahead_row(row)
    near = (dx > -scene["length"][row]) & (dx < within)
    if ahead >= 0:
        near &= x[mergers] < x[ahead]
    return bool(near.any())


def _ends(scene: TwinScene, bodies: np.ndarray, x0: float, x1: float) -> float | None:
    """The front end of the farthest of ``bodies`` (a mask) between ``x0`` (less a car length) and ``x1``."""
    x, half = scene["x"], scene["length"] / 2
    there = bodies & (x + half > x0 - 5.0) & (x - half < x1)
    return float((x + half)[there].max()) if there.any() else None


def _obstacle_ends(scene: TwinScene, lane: int, x0: float, x1: float) -> float | None:
    """The front end of the farthest obstacle (a stalled object, a broken-down CAV, a crashed vehicle) reaching
    into ``lane`` between ``x0`` (a member's centre, a car length of margin behind) and ``x1``; None if none."""
    kind = scene["kind"]
    fixed = (kind == KIND_STATIC) | (kind == KIND_BROKEN) | scene["crashed"]
    return _ends(scene, fixed & askew(scene, lane), x0, x1)


def _detour(scene: TwinScene, row: int, target: int, front: float) -> int | None:
    """The lane in which member ``row`` makes for the platoon's front at ``front`` [m]: ``target`` if no obstacle
    stands in it in between, else the lane nearest to its own in which none stands up to the obstacle's end
    (its own first: it drives past, then rejoins), else None."""
    end = _obstacle_ends(scene, target, scene["x"][row], front)
    if end is None:
        return target
    own = int(scene["lane"][row])
    free = [ln for ln in range(scene.n_lanes) if ln != target and _obstacle_ends(scene, ln, scene["x"][row], end) is None]
    return min(free, key=lambda ln: (abs(ln - own), abs(ln - target))) if free else None


def _near_hazard(scene: TwinScene, behind: float, lead: float, reach: float) -> bool:
    """An obstacle (a stalled object, a broken-down or crashed car), in any lane, ends ahead of ``behind`` (a member's
    centre) and less than ``PASS_BEFORE_WAIT`` behind ``lead`` (the leader's), and starts less than ``reach`` ahead of
    it: a leader that waited there would hold its lane by the hazard, where the members stuck behind it merge."""
    kind, x, half = scene["kind"], scene["x"], scene["length"] / 2
    fixed = (kind == KIND_STATIC) | (kind == KIND_BROKEN) | scene["crashed"]
    front = x + half
    return bool((fixed & (front > behind - 5.0) & (front > lead - PASS_BEFORE_WAIT) & (x - half < lead + reach)).any())


def _standing_ends(scene: TwinScene, lane: int, x0: float, x1: float, members: np.ndarray) -> float | None:
    """The front end of the farthest standing body (an obstacle, or a car queued or stalled: not a member)
    reaching into ``lane`` between ``x0`` (less a car length) and ``x1``; None if none."""
    standing = askew(scene, lane)
    standing[members] = False
    return _ends(scene, standing, x0, x1)


def _free_lanes(scene: TwinScene, row: int, members: np.ndarray, reach: float) -> list[int]:
    """When an obstacle (a stalled object, a broken-down or crashed car: it will not move) stands in member
    ``row``'s lane within ``reach``: the lanes free of standing bodies (the obstacle's, cars queued behind it) up
    to the end of the farthest standing in its own lane there, nearest to its own first; else [] (also when no
    lane is free).  Cars halted in a queue without an obstacle ahead will move again: they do not count."""
    own, x = int(scene["lane"][row]), scene["x"][row]
    if _obstacle_ends(scene, own, x, x + reach) is None:
        return []
    end = _standing_ends(scene, own, x, x + reach, members)
    free = [ln for ln in range(scene.n_lanes) if ln != own and _standing_ends(scene, ln, x, end, members) is None]
    return sorted(free, key=lambda ln: abs(ln - own))


def _way_round(scene: TwinScene, row: int, members: np.ndarray, reach: float) -> int | None:
    """The nearest of ``_free_lanes`` round an obstacle in member ``row``'s lane within ``reach``; else None."""
    free = _free_lanes(scene, row, members, reach)
    return free[0] if free else None


def rejoin_probs(scene: TwinScene, fsm: PlatoonFSM, holds: list[int] | None = None) -> np.ndarray | None:
    """(N, 5) proposals of the reformation, or None when the scene does not call for it.  ``holds``, if given,
    collects the CAVs (indices) that drop back to open the gap for a member stuck behind an obstacle
    (``_stuck``): the Decider keeps their DECELERATE rather than have them follow the mate ahead with the LQR."""
    if fsm.last_threat not in ("split", "spread"):
        return None
    x, v, cav = scene["x"], scene["speed"], scene.cav_rows()
    rows = platoon_rows(scene)
    if rows.size < 2:
        return None
    order = rows[np.argsort(-x[rows], kind="stable")]
    others = np.ones(scene.size, bool)
    others[rows] = False
    target = rejoin_lane(scene, fsm, order, others)
    if target is None:
        return None
    lanes = scene["target_lane"]  # where each member is, or is going
    half = scene["length"] / 2
    gaps = x[order[:-1]] - x[order[1:]] - half[order[:-1]] - half[order[1:]]  # gaps[k]: order[k] to order[k+1]
    front = x[order[lanes[order] == target][0]]  # the platoon's front member in the rejoin lane
    probs = np.tile(_probs((CRUISE, DECELERATE, ACCELERATE)), (len(cav), 1))
    for i, r in enumerate(cav):
        if r not in rows:
            continue
        k = int(np.flatnonzero(order == r)[0])
        waits = False
        want = _detour(scene, r, target, front) if k > 0 else target
        if want is None:  # every lane is blocked before the platoon's front: it stays behind
            probs[i] = _probs((DECELERATE, CRUISE))
        elif want != target:  # the rejoin lane is blocked before its front: pass the obstacle where it is free
            probs[i] = (_probs((CRUISE, ACCELERATE, DECELERATE)) if want == lanes[r] else
                        _probs((LEFT if lanes[r] > want else RIGHT, CRUISE, DECELERATE)))
        elif lanes[r] != target:
            toward = LEFT if lanes[r] > target else RIGHT  # lanes are numbered from the left
            slot = (DECELERATE if _slot_behind(scene, r, target, fsm.side_range, rows) else
                    ACCELERATE if _lags_lane(scene, r, target, fsm.side_range)
                    and _obstacle_ends(scene, int(lanes[r]), x[r], x[r] + fsm.blocked_range) is None else CRUISE)
            # its own lane blocked by an obstacle ahead: failing the change toward the platoon, one into any free
            # lane (past the obstacle it rejoins) rather than queue behind it (TA seed 7123, development)
            free = _free_lanes(scene, r, rows, fsm.blocked_range) if lanes[r] == scene["lane"][r] else []
            aside = tuple(LEFT if ln < lanes[r] else RIGHT for ln in free)
            probs[i] = _probs((toward, *aside, slot, CRUISE, DECELERATE))
        elif _opens_gap(scene, r, order[lanes[order] != target], fsm.side_range):
            probs[i] = _probs((DECELERATE, CRUISE, ACCELERATE))
            if holds is not None and _opens_gap(scene, r, _stuck(scene, fsm, order[lanes[order] != target]),
                                                fsm.side_range):
                holds.append(i)
        elif k == 0:  # the leader waits for a member falling behind (not for one that is stuck)
            g = int(np.argmax(gaps))
            lags = gaps[g] > fsm.join_gap / 2 and v[r] >= v[order[g + 1]]
            hazard = lags and _near_hazard(scene, x[order[g + 1]], x[r], fsm.blocked_range)
            waits = lags and not hazard
            if waits and v[r] >= 1.5 * WAIT_MIN_SPEED:  # one step down (rint(v / 5) - 1) keeps WAIT_MIN_SPEED
                probs[i] = _probs((DECELERATE, CRUISE, ACCELERATE))
            elif hazard and v[r] < DRIVE_ON_SPEED:  # it drives on past the hazard, then waits (TA seed 7123)
                probs[i] = _probs((ACCELERATE, CRUISE, DECELERATE))
        elif gaps[k - 1] > fsm.join_gap:
            probs[i] = _probs((ACCELERATE, CRUISE, DECELERATE))
        if np.argmax(probs[i]) == CRUISE and not (k == 0 and waits) and _starts(scene, fsm, r):
            probs[i] = _probs((ACCELERATE, CRUISE, DECELERATE))
    return probs


def _stuck(scene: TwinScene, fsm: PlatoonFSM, rows: np.ndarray) -> np.ndarray:
    """Those of ``rows`` in a lane with an obstacle ahead within the FSM's ``blocked_range``: they merge or queue
    (TA seed 7253, development: a member merging beside a mate that followed its predecessor with the LQR
    instead of dropping back queued behind the accident and halted there for good)."""
    x, lanes = scene["x"], scene["lane"]
    return np.array([r for r in rows if _obstacle_ends(scene, int(lanes[r]), x[r], x[r] + fsm.blocked_range)
                     is not None], dtype=int)


def _starts(scene: TwinScene, fsm: PlatoonFSM, row: int) -> bool:
    """Member ``row`` is slower than ``WAIT_MIN_SPEED`` with its way ahead clear, of mates too, by the FSM's hold
    thresholds: it accelerates rather than cruise (keeping the speed of a halt in a wave is standing for good; one
    halted mid lane change completes it only once it moves: FO seed 5000)."""
    if scene["speed"][row] >= WAIT_MIN_SPEED:
        return False
    rest = np.ones(scene.size, bool)
    rest[row] = False
    return fsm.clear_ahead(scene, row, rest, hold=True)


def _reorder(p: np.ndarray, first: tuple[int, ...] = (), last: tuple[int, ...] = ()) -> np.ndarray:
    """The ranking of ``p`` with ``first`` put first and ``last`` put last, as probabilities."""
    ranked = [int(a) for a in np.argsort(-p, kind="stable")]
    mid = [a for a in ranked if a not in first and a not in last]
    return _probs(tuple(first) + tuple(mid) + tuple(a for a in ranked if a in last and a not in first))


def cohere_probs(scene: TwinScene, probs: np.ndarray, fsm: PlatoonFSM | None = None) -> np.ndarray:
    """The DRL's (N, 5) proposals re-ranked so that followers follow their leader's lane.

    The frontmost active member leads; while its lane is clear ahead (the FSM's enter
    thresholds) it ranks its lane changes last, else its proposal stays.  A follower in (or
    going to) another lane than the leader's ranks the change toward the leader's lane first
    and the one away last; one in the leader's lane ranks lane changes last.  Before all these, a
    member (leader or follower) in a lane blocked by an obstacle ranks the change toward the nearest
    lane free of standing bodies first and the one away last (each on its own: the platoon rejoins later).  Only the ranking
    changes (a re-ranked row carries the weights of ``_probs``): the shield still takes the
    first safe option, so a member swerves when nothing else is safe."""
    rows = platoon_rows(scene)
    if rows.size < 2:
        return probs
    x, lanes, cav = scene["x"], scene["target_lane"], scene.cav_rows()
    lead = rows[np.argmax(x[rows])]
    pl = int(lanes[lead])
    pace = None
    if fsm is not None and fsm.overtake and fsm.last_threat in ("pace", "ahead") \
            and (lanes[rows] == pl).all() and (scene["lane"][rows] == pl).all():
        pace = pace_lane(scene, rows)
        if pace is not None:  # the leader goes first, the reformation brings the others (agents.tricod.overtake)
            fsm.pace_target, fsm.pace_left = pace, PACE_HOLD
    out = np.array(probs, dtype=float, copy=True)
    others = np.ones(scene.size, bool)
    others[rows] = False
    for i, r in enumerate(cav):
        if r not in rows:
            continue
        way = (_way_round(scene, r, rows, fsm.blocked_range)
               if fsm is not None and lanes[r] == scene["lane"][r] else None)
        if way is not None:  # an obstacle blocks its lane ahead: every member makes its own way round it
            toward, away = (LEFT, RIGHT) if way < lanes[r] else (RIGHT, LEFT)
            out[i] = _reorder(out[i], first=(toward,), last=(away,))
            continue
        if r == lead and pace is not None:
            toward, away = (LEFT, RIGHT) if pace < pl else (RIGHT, LEFT)
            out[i] = _reorder(out[i], first=(toward,), last=(away,))
            continue
        if r == lead:
            behind = x[lead] - max(x[q] for q in rows if q != lead) - 5.0  # bumper gap to the nearest member
            last = (ACCELERATE,) if behind > LEADER_RUNS_AWAY else ()  # no speeding away from the platoon
            if fsm is not None and fsm.clear_ahead(scene, r, others):
                last += (LEFT, RIGHT)
            if last:
                out[i] = _reorder(out[i], last=last)
            continue
        if lanes[r] != pl:
            out[i] = _reorder(out[i], first=(LEFT if lanes[r] > pl else RIGHT,), last=(RIGHT if lanes[r] > pl else LEFT,))
        else:
            out[i] = _reorder(out[i], last=(LEFT, RIGHT))
    return out
