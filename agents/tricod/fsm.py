"""The adaptive switching mechanism (the paper's Algorithm 2) as a two-state machine.

S1 (LQR formation keeping) while the scene is routine, S2 (safety-enhanced DRL) otherwise.
Routine is the paper's L_safe idea judged by time, not by an empty lane (at 20 veh/km/lane
there is a vehicle every 50 m, so an empty stretch of lane rarely exists):

* every active CAV is in one lane, not changing lanes, each within ``join_gap`` of its
  platoon predecessor (the range in which the LQR sees it), with no other vehicle between;
* no vehicle is changing lanes into the platoon's lane beside it (from ``side_range``
  behind the tail to the leader);
* the vehicle ahead of the leader in that lane (or changing into it) is at least
  ``time_gap`` seconds away, at least ``ttc`` seconds to collision if the leader closes on
  it, and not standing within ``blocked_range`` (a stalled car 150 m ahead is no TTC threat
  yet, but it blocks the lane: the DRL layer, not the LQR, takes the platoon round it);
* the vehicle behind the tail closes on it no faster than ``ttc_behind`` allows;
* no adjacent lane is faster with room for the whole platoon (``agents.tricod.overtake``; ``pace``:
  in S2 the leader changes lanes first, the reformation brings the followers after it).

Hysteresis: entering S1 needs the ``*_enter`` thresholds for ``enter_dwell`` consecutive
steps (at an episode's first step, with no mode to flap from, they are enough at once); S1
holds while the looser ``*_hold`` thresholds do and is left at the first step they fail
(leaving is never delayed).  The coordinator's shield checks every S1 command; a veto
(``veto``) leaves S1 too and restarts the entry dwell, so S1 never flaps faster than
``enter_dwell``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.tricod.overtake import pace_lane
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV, SLIDE_TIME

STANDING = 1.0  # [m/s] slower than this: standing (stalled, broken down, queued at a halt)
CAV_HALF_WIDTH = 1.0  # [m] PlatoonVehicle.WIDTH / 2


def askew(scene: TwinScene, lane: int) -> np.ndarray:
    """(M,) standing bodies (a crashed car askew across two lanes) reaching into the path of a vehicle
    driving on the centre of ``lane``, whatever lane their centre is in.  A crashed car still sliding counts
    in every lane it reaches into on its way to rest (``SLIDE_TIME``; TA seed 7: one slid from the next lane
    into the platoon's, 0.07 m outside its path when first judged)."""
    y, h, v = scene["y"], scene["heading"], scene["speed"]
    ext = 0.5 * scene["length"] * np.abs(np.sin(h)) + 0.5 * scene["width"] * np.abs(np.cos(h))
    standing = (v < STANDING) | scene["crashed"]
    rest = y + np.where(scene["crashed"], np.maximum(v, 0.0) * np.sin(h) * SLIDE_TIME, 0.0)
    c = lane * scene.lane_width
    off = np.maximum(0.0, np.maximum(np.minimum(y, rest) - c, c - np.maximum(y, rest)))  # centre line to the way
    return standing & (off < ext + CAV_HALF_WIDTH)


def platoon_rows(scene: TwinScene) -> np.ndarray:
    """Scene rows of the platoon's active members (broken-down CAVs excluded), by CAV index."""
    return np.array([r for r in scene.cav_rows() if r >= 0 and scene["kind"][r] == KIND_CAV], dtype=int)


@dataclass
class PlatoonFSM:
    time_gap_enter: float = 0.6  # [s] leader's gap to the vehicle ahead / own speed
    time_gap_hold: float = 0.4  # [s]
    ttc_enter: float = 6.0  # [s] to the vehicle ahead of the leader
    ttc_hold: float = 4.0  # [s]
    ttc_behind_enter: float = 4.0  # [s] from the vehicle behind the tail (it sees the platoon and brakes)
    ttc_behind_hold: float = 2.5  # [s]
    join_gap: float = 60.0  # [m] bumper gap of a follower to its predecessor (the LQR's sensing range)
    blocked_range: float = 200.0  # [m] a standing vehicle this close ahead blocks the lane (d_vision)
    side_range: float = 30.0  # [m] lane changes into the platoon's lane watched this far behind its tail
    enter_dwell: int = 8  # [steps] about 0.5 s at 15 Hz
    exit_dwell: int = 1  # [steps]
    overtake: bool = True  # a faster adjacent lane with room for the platoon is a threat ("pace")

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self.mode = "S2"
        self._count = 0
        self._first = True
        self.last_threat = ""
        self.pace_target: int | None = None  # the lane an overtaking platoon goes to (agents.tricod.overtake)
        self.pace_left = 0  # [steps] it is kept as the rejoin lane this long at most

    def routine(self, scene: TwinScene, hold: bool = False) -> bool:
        """Whether the scene is routine, with the thresholds of entering (or of holding) S1."""
        return not self.threat(scene, hold)

    def threat(self, scene: TwinScene, hold: bool = False) -> str:
        """Why the scene is not routine ("" if it is): split, spread, intruder, cut_in, ahead, behind, pace."""
        lane, tlane, x = scene["lane"], scene["target_lane"], scene["x"]
        rows = platoon_rows(scene)
        if rows.size == 0:
            return "no_platoon"
        if len(set(lane[rows].tolist()) | set(tlane[rows].tolist())) != 1:
            return "split"
        pl = int(lane[rows[0]])
        half = scene["length"] / 2
        rows = rows[np.argsort(-x[rows], kind="stable")]
        lead, tail = rows[0], rows[-1]
        gaps = x[rows[:-1]] - x[rows[1:]] - half[rows[:-1]] - half[rows[1:]]
        if (gaps > self.join_gap).any():
            return "spread"
        others = np.ones(scene.size, bool)
        others[rows] = False
        there = others & ((lane == pl) | askew(scene, pl))
        if (there & (x < x[lead]) & (x > x[tail])).any():
            return "intruder"
        changing_in = others & (tlane == pl) & (lane != pl)
        if (changing_in & (x > x[tail] - self.side_range) & (x <= x[lead])).any():
            return "cut_in"
        if not self.clear_ahead(scene, lead, others, hold):
            return "ahead"
        v = scene["speed"]
        behind = np.flatnonzero(others & (lane == pl) & (x < x[tail]))
        if behind.size:
            b = behind[np.argmax(x[behind])]
            gap = x[tail] - x[b] - half[tail] - half[b]
            if gap < (self.ttc_behind_hold if hold else self.ttc_behind_enter) * (v[b] - v[tail]):
                return "behind"
        if self.overtake and pace_lane(scene, rows) is not None:
            return "pace"
        return ""

    def clear_ahead(self, scene: TwinScene, row: int, others: np.ndarray, hold: bool = False) -> bool:
        """The nearest of ``others`` ahead of ``row`` in its lane is far enough, in time gap and in TTC."""
        x, v, half = scene["x"], scene["speed"], scene["length"] / 2
        lane = int(scene["lane"][row])
        there = (scene["lane"] == lane) | (scene["target_lane"] == lane) | askew(scene, lane)
        ahead = np.flatnonzero(others & there & (x > x[row]))
        if not ahead.size:
            return True
        gaps = x[ahead] - x[row] - half[ahead] - half[row]
        if ((v[ahead] < STANDING) & (gaps < self.blocked_range)).any():
            return False  # a standing car or object (even behind others): the lane is blocked
        k = np.argmin(x[ahead])
        a, gap = ahead[k], gaps[k]
        tg, ttc = (self.time_gap_hold, self.ttc_hold) if hold else (self.time_gap_enter, self.ttc_enter)
        return not (gap < tg * max(v[row], 1.0) or gap < ttc * (v[row] - v[a]))

    def update(self, scene: TwinScene, step: int = 0) -> tuple[str, bool]:
        """Advance one step; returns (mode, switched)."""
        self.last_threat = self.threat(scene, hold=self.mode == "S1")
        self.pace_left -= 1
        if self.pace_left <= 0 or self.last_threat not in ("split", "spread", "pace", "ahead"):
            self.pace_target = None
        want = "S2" if self.last_threat else "S1"
        if self._first:  # nothing to flap from yet: the first step takes the mode the scene calls for
            self._first = False
            if want != self.mode:
                self.mode, self._count = want, 0
                return self.mode, True
        if want == self.mode:
            self._count = 0
            return self.mode, False
        self._count += 1
        need = self.enter_dwell if want == "S1" else self.exit_dwell
        if self._count >= need:
            self.mode, self._count = want, 0
            return self.mode, True
        return self.mode, False

    def veto(self) -> None:
        """The shield rejected this tick's S1 command: back to S2, the entry dwell starts again."""
        self.mode, self._count = "S2", 0
