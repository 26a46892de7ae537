"""Episode metrics as pure functions of a recorded trajectory.

Definitions (per episode; the bench averages them over episodes):

* ``avg_speed`` [m/s]: mean longitudinal speed of the platoon's active members over steps.
* ``avg_headway`` [m]: mean bumper-to-bumper gap from each active member to the vehicle
  directly ahead in its lane (steps with no vehicle ahead within ``HEADWAY_RANGE`` skipped).
* ``min_ttc`` [s]: minimum time to collision between a member and an HDV (or stalled
  vehicle) adjacent in the same lane, for closing pairs only, capped at ``TTC_CAP``.
* ``max_drac`` [m/s^2]: maximum deceleration rate to avoid a crash, (v_f - v_l)^2 / (2 gap),
  of a member behind any closing vehicle in its lane.
* ``collision``: some member was in a crash (an HDV-only crash does not count; it is
  reported apart as ``hdv_only_crashes``).
* ``passed``: no collision, and every active member either got beyond the hazard
  (stalled vehicles or the broken-down leader) or halted safely before it
  (speed < ``HALT_SPEED``, the paper counts a safe halt as a pass); in scenarios without
  such a hazard, no collision up to the time limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TTC_CAP = 30.0  # [s]
HEADWAY_RANGE = 200.0  # [m]
HALT_SPEED = 0.5  # [m/s]
ROLE_HDV, ROLE_CAV, ROLE_STALLED = 0, 1, 2


@dataclass
class Trace:
    """Per-step arrays of every entity (vehicles, then stalled objects), shape (T, M)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray  # longitudinal speed [m/s]
    lane: np.ndarray  # int lane ids
    crashed: np.ndarray  # bool
    active: np.ndarray  # bool: member of the platoon and not broken down
    role: np.ndarray  # (M,) ROLE_*
    length: np.ndarray  # (M,) [m]
    cav_cols: np.ndarray  # (N,) column of each CAV

    @property
    def steps(self) -> int:
        return self.x.shape[0]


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
    return all(trace.x[last, c] > end or (trace.x[last, c] < hazard_x and trace.vx[last, c] < HALT_SPEED)
               for c in members)


def episode_metrics(trace: Trace, hazard_x: float | None = None, hazard_end_x: float | None = None,
                    broken_col: int | None = None) -> dict:
    act = trace.active[:, trace.cav_cols]
    speeds = trace.vx[:, trace.cav_cols][act]
    hw = headways(trace)
    return {
        "steps": int(trace.steps),
        "avg_speed": float(speeds.mean()) if speeds.size else 0.0,
        "avg_headway": float(np.nanmean(hw)) if np.isfinite(hw).any() else float("nan"),
        "min_ttc": float(ttc_series(trace).min()) if trace.steps else TTC_CAP,
        "max_drac": float(drac_series(trace).max()) if trace.steps else 0.0,
        "collision": collided(trace),
        "passed": passed(trace, hazard_x, hazard_end_x, broken_col),
    }


def aggregate(episodes: list[dict]) -> dict:
    """Mean over episodes of per-episode metrics (rates for the booleans)."""
    if not episodes:
        return {"episodes": 0}
    out = {"episodes": len(episodes)}
    out["collision_rate"] = float(np.mean([e["collision"] for e in episodes]))
    out["pass_rate"] = float(np.mean([e["passed"] for e in episodes]))
    for k in ("avg_speed", "avg_headway", "min_ttc", "max_drac"):
        vals = np.array([e[k] for e in episodes], dtype=float)
        out[k] = float(np.nanmean(vals)) if np.isfinite(vals).any() else None
    for k in ("reward", "hdv_only_crashes"):
        if all(k in e for e in episodes):
            out[k] = float(np.mean([e[k] for e in episodes]))
    return out
