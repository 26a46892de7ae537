"""RSS, as an independent judge of the platoon: Mobileye's safe longitudinal distance (Shalev-Shwartz, Shammah,
Shashua 2017, Definition 1) between each member and the non-member ahead or behind it in its lane.

RSS lets the rear car accelerate at ``a_max`` during its response time ``rho``, then brake at no less than
``b_min``, while the front car brakes at up to ``b_max``; the safe distance is what the rear one covers more before
both stand.  Judged here with the shield's assumptions (``configs/shield.yaml``) for the bodies and response times
and the CAV's command limit for ``a_max``: a member behind a non-member answers in ``response_hdv`` and brakes at
``cav_brake_max``, the non-member brakes at ``hdv_brake_max``; a non-member behind a member answers in
``rear_response`` and brakes at ``rear_brake``, and may accelerate at highway-env's comfort maximum (3 m/s^2)
meanwhile; the member ahead brakes at ``cav_brake_max``.  Mates are not judged: they cooperate, as in the shield.

Where the shield and RSS differ (``tests/world/test_rss.py``): the shield's margin assumes the follower keeps its
speed through the response (its command for the tick is known) and takes the exact worst case of both braking
profiles (``world.shield.closing_distance``), which is more than RSS's stopping-point difference whenever the
follower brakes harder than the leader; RSS assumes acceleration during the response.  ``ad-rss``, the reference
implementation, checks ``safe_distance`` in the tests.  Pure computation.
"""

from __future__ import annotations

import numpy as np

from world.dimensions import CAV_ACC_MAX, IDM_DEFAULTS
from world.metrics import ROLE_CAV, Trace, _pair, neighbours
from world.shield import ShieldConfig


def safe_distance(v_rear: float, v_front: float, rho: float, a_max: float, b_min: float, b_max: float) -> float:
    """RSS's safe longitudinal distance [m], same direction (Definition 1), at least 0."""
    v_rear, v_front = max(v_rear, 0.0), max(v_front, 0.0)
    v_after = v_rear + rho * a_max
    return max(v_rear * rho + 0.5 * a_max * rho * rho + v_after * v_after / (2.0 * b_min)
               - v_front * v_front / (2.0 * b_max), 0.0)


def _safe(v_rear, v_front, rho, a_max, b_min, b_max):
    v_rear, v_front = np.maximum(v_rear, 0.0), np.maximum(v_front, 0.0)
    v_after = v_rear + rho * a_max
    return np.maximum(v_rear * rho + 0.5 * a_max * rho * rho + v_after ** 2 / (2.0 * b_min)
                      - v_front ** 2 / (2.0 * b_max), 0.0)


def violations(trace: Trace, shield: ShieldConfig) -> np.ndarray:
    """(T,) True where some active member is closer than RSS's safe distance to a non-member ahead or behind."""
    fa, fb = neighbours(trace)
    cav = np.broadcast_to(trace.cav_cols, fa.shape)
    act = trace.active[:, trace.cav_cols]
    t = np.arange(trace.steps)[:, None]
    out = np.zeros(fa.shape, bool)
    for follower, leader, other, member_behind in ((cav, fa, fa, True), (fb, cav, fb, False)):
        gap, _closing, valid = _pair(trace, follower, leader)
        ok = valid & act & (trace.role[np.where(other >= 0, other, 0)] != ROLE_CAV)
        vr = trace.vx[t, np.where(follower >= 0, follower, 0)]
        vf = trace.vx[t, np.where(leader >= 0, leader, 0)]
        if member_behind:
            need = _safe(vr, vf, shield.response_hdv, CAV_ACC_MAX, shield.cav_brake_max, shield.hdv_brake_max)
        else:
            need = _safe(vr, vf, shield.rear_response, IDM_DEFAULTS["a"], shield.rear_brake, shield.cav_brake_max)
        out |= ok & (gap < need)
    return out.any(axis=1)


def violation_share(trace: Trace, shield: ShieldConfig) -> float:
    """The share of steps with an RSS violation of some member (``rss_violation_share``)."""
    v = violations(trace, shield)
    return float(v.mean()) if v.size else 0.0
