"""RSS, as an independent judge of the platoon: Mobileye's safe longitudinal and lateral distances (Shalev-Shwartz,
Shammah, Shashua 2017, Definitions 1 and 4) between each member and every non-member; a step is an RSS violation
where, for some member and some non-member, both distances are unsafe (RSS's dangerous situation).

Longitudinal: the rear car accelerates at ``a_max`` during its response time ``rho``, then brakes at no less than
``b_min``, while the front car brakes at up to ``b_max``; the safe distance is what the rear one covers more before
both stand.  Judged with the shield's assumptions (``configs/shield.yaml``) and the CAV's command limit for
``a_max``: a member behind a non-member answers in ``response_hdv`` and brakes at ``cav_brake_max``, the non-member
brakes at ``hdv_brake_max``; a non-member behind a member answers in ``rear_response`` and brakes at
``rear_brake``, and may accelerate at highway-env's comfort maximum (3 m/s^2) meanwhile; the member ahead brakes at
``cav_brake_max``.  Bodies that overlap lengthwise are longitudinally unsafe.

Lateral: each car may accelerate toward the other at ``LAT_ACCEL_MAX`` during its response time (the member's
``response_hdv``, the non-member's ``rear_response``), then brakes its lateral speed at ``LAT_BRAKE_MIN``; the
safe distance is the margin ``LAT_MARGIN`` plus how much closer they come.  The shield has no lateral dynamics (it
judges a lane change by the lanes the body overlaps), so these three are not its: they are the defaults of
CARLA's RSS sensor and of Apollo's RSS decider (0.2 and 0.8 m/s^2, 0.1 m), assumed for every car.  Lateral speed
is the trace's ``y`` differentiated at the decision rate; both bodies are ``VEHICLE_WIDTH`` wide.  As ad-rss, the
margin is added before the distance is clipped at 0.  Cars in one lane overlap laterally, so there the rule is the
longitudinal one.

Mates are not judged: they cooperate, as in the shield.  Where the shield and RSS differ (``tests/world/test_rss.py``):
the shield's margin assumes the follower keeps its speed through the response (its command for the tick is known)
and takes the exact worst case of both braking profiles (``world.shield.closing_distance``), which is more than
RSS's stopping-point difference whenever the follower brakes harder than the leader; RSS assumes acceleration
during the response.  ``ad-rss``, the reference implementation, checks both distances in the tests.  Pure
computation.
"""

from __future__ import annotations

import numpy as np

from world.dimensions import CAV_ACC_MAX, IDM_DEFAULTS, VEHICLE_WIDTH
from world.metrics import ROLE_CAV, Trace
from world.shield import ShieldConfig

LAT_ACCEL_MAX = 0.2  # [m/s^2] lateral acceleration toward the other car during the response (CARLA, Apollo RSS)
LAT_BRAKE_MIN = 0.8  # [m/s^2] lateral braking after it
LAT_MARGIN = 0.1  # [m] lateral fluctuation margin of the pair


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


def lateral_offset(v, rho, accel, brake):
    """How far a car moving sideways at ``v`` gets (signed) if it accelerates at ``accel`` (toward the other car) for
    ``rho``, then brakes its lateral speed to 0 at ``brake``; moving away after its response, it counts as stopped
    there (ad-rss's stated braking pattern: the braking is the worst case only toward the other)."""
    v_after = v + accel * rho
    toward = np.sign(v_after) == np.sign(accel)
    return v * rho + 0.5 * accel * rho * rho + np.where(toward, np.sign(v_after) * v_after * v_after / (2.0 * brake),
                                                        0.0)


def safe_lateral_distance(v_left, v_right, rho_left: float, rho_right: float, accel: float = LAT_ACCEL_MAX,
                          brake: float = LAT_BRAKE_MIN, margin: float = LAT_MARGIN):
    """RSS's safe lateral distance [m] (Definition 4) of a car on the left and one on the right, lateral speeds
    positive rightward (toward the right car), at least 0."""
    closer = (lateral_offset(v_left, rho_left, accel, brake) - lateral_offset(v_right, rho_right, -accel, brake))
    return np.maximum(closer + margin, 0.0)


def violations(trace: Trace, shield: ShieldConfig, dt: float) -> np.ndarray:
    """(T,) True where some active member and some non-member are closer than RSS's safe distance both
    longitudinally and laterally; ``dt``: the trace's step [s] (lateral speeds)."""
    c = np.asarray(trace.cav_cols)
    others = np.flatnonzero(trace.role != ROLE_CAV)
    if trace.steps == 0 or others.size == 0:
        return np.zeros(trace.steps, bool)
    vy = np.gradient(trace.y, dt, axis=0) if trace.steps > 1 else np.zeros_like(trace.y)
    xm, xo = trace.x[:, c, None], trace.x[:, None, others]  # (T, N, 1), (T, 1, K)
    vm, vo = trace.vx[:, c, None], trace.vx[:, None, others]
    ahead = xo > xm  # the non-member in front
    gap_lon = np.abs(xo - xm) - (trace.length[c][:, None] + trace.length[others][None, :]) / 2
    need_ahead = _safe(vm, vo, shield.response_hdv, CAV_ACC_MAX, shield.cav_brake_max, shield.hdv_brake_max)
    need_behind = _safe(vo, vm, shield.rear_response, IDM_DEFAULTS["a"], shield.rear_brake, shield.cav_brake_max)
    lon_unsafe = gap_lon < np.where(ahead, need_ahead, need_behind)
    ym, yo = trace.y[:, c, None], trace.y[:, None, others]
    vym, vyo = vy[:, c, None], vy[:, None, others]
    member_left = ym <= yo  # y grows rightward (lane 0 is the leftmost)
    need_lat = np.where(member_left, safe_lateral_distance(vym, vyo, shield.response_hdv, shield.rear_response),
                        safe_lateral_distance(vyo, vym, shield.rear_response, shield.response_hdv))
    lat_unsafe = np.abs(yo - ym) - VEHICLE_WIDTH < need_lat
    act = trace.active[:, c, None]
    return (act & lon_unsafe & lat_unsafe).any(axis=(1, 2))


def violation_share(trace: Trace, shield: ShieldConfig, dt: float) -> float:
    """The share of steps with an RSS violation of some member (``rss_violation_share``)."""
    v = violations(trace, shield, dt)
    return float(v.mean()) if v.size else 0.0
