"""RSS as an independent oracle: our safe distance equals ad-rss's (the reference implementation), the shield's
stopping rule is never laxer than RSS's on the same assumptions (by how much it is stricter, and why), and the
metric counts the steps where a member is closer than RSS allows."""

import numpy as np
import pytest

from world.metrics import ROLE_CAV, ROLE_HDV, Trace
from world.rss import LAT_ACCEL_MAX, LAT_BRAKE_MIN, LAT_MARGIN, safe_distance, safe_lateral_distance, \
    violation_share, violations
from world.shield import DEFAULT_SHIELD as S
from world.shield import closing_distance


def _obj(v, brake_min, brake_max, accel_max, rho, v_lat=0.0, lat=(0.2, 0.8), margin=0.0):
    ad_rss = pytest.importorskip("ad_rss")
    P, C, W = ad_rss.physics, ad_rss.rss.core, ad_rss.rss.world
    if True:
        o = C.RelativeObjectState()
        o.object_type = W.ObjectType.OtherVehicle
        d = o.dynamics
        d.alpha_lon.accel_max, d.alpha_lon.brake_max = P.Acceleration(accel_max), P.Acceleration(-brake_max)
        d.alpha_lon.brake_min = d.alpha_lon.brake_min_correct = P.Acceleration(-brake_min)
        d.alpha_lat.accel_max, d.alpha_lat.brake_min = P.Acceleration(lat[0]), P.Acceleration(-lat[1])
        d.lateral_fluctuation_margin = P.Distance(margin)
        d.response_time, d.max_speed_on_acceleration = P.Duration(rho), P.Speed(100.0)
        u = d.unstructured_settings
        u.pedestrian_turning_radius, u.drive_away_max_angle = P.Distance(2.0), P.Angle(2.4)
        u.vehicle_yaw_rate_change, u.vehicle_min_radius = P.AngularAcceleration(0.3), P.Distance(3.5)
        u.vehicle_trajectory_calculation_step = P.Duration(0.2)
        st = o.unstructured_object_state
        st.yaw, st.yaw_rate, st.steering_angle = P.Angle(0.0), P.AngularVelocity(0.0), P.Angle(0.0)
        st.dimension.length, st.dimension.width = P.Distance(5.0), P.Distance(2.0)
        st.center_point.x = st.center_point.y = P.Distance(0.0)
        st.speed_range.minimum = st.speed_range.maximum = P.Speed(v)
        so = o.structured_object_state
        so.velocity.speed_lon_min = so.velocity.speed_lon_max = P.Speed(v)
        so.velocity.speed_lat_min = so.velocity.speed_lat_max = P.Speed(v_lat)
        so.distance_to_enter_intersection = so.distance_to_leave_intersection = P.Distance(1000.0)
        so.is_in_correct_lane = True
        return o


def _adrss_distance(v_rear, v_front, rho, a_max, b_min, b_max):
    ad_rss = pytest.importorskip("ad_rss")
    out = ad_rss.physics.Distance(0.0)
    assert ad_rss.rss.structured.calculateSafeLongitudinalDistanceSameDirection(
        _obj(v_front, b_max, b_max, a_max, rho), _obj(v_rear, b_min, b_min, a_max, rho), out)
    return out.mDistance


def test_safe_lateral_distance_is_ad_rss_s():
    """ad-rss's lateral speeds are positive toward the right car (checked: the left one at +1 m/s needs more)."""
    ad_rss = pytest.importorskip("ad_rss")
    rng = np.random.default_rng(5)
    for _ in range(200):
        vl, vr, rl, rr = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.05, 1.5), rng.uniform(0.05, 1.5)
        acc, brk, mu = rng.uniform(0.1, 2), rng.uniform(0.3, 4), rng.uniform(0, 0.5)
        out = ad_rss.physics.Distance(0.0)
        assert ad_rss.rss.structured.calculateSafeLateralDistance(
            _obj(20, 4, 8, 3, rl, v_lat=vl, lat=(acc, brk), margin=mu),
            _obj(20, 4, 8, 3, rr, v_lat=vr, lat=(acc, brk), margin=mu), out)
        assert safe_lateral_distance(vl, vr, rl, rr, acc, brk, mu) == pytest.approx(out.mDistance, abs=1e-6)
    assert safe_lateral_distance(1.0, 0.0, 0.2, 0.2) > safe_lateral_distance(-1.0, 0.0, 0.2, 0.2)


def test_safe_distance_is_ad_rss_s():
    rng = np.random.default_rng(3)
    for _ in range(200):
        v_r, v_f, rho = rng.uniform(0, 35), rng.uniform(0, 35), rng.uniform(0.05, 1.5)
        a_max, b_min, b_max = rng.uniform(0, 4), rng.uniform(2, 9), rng.uniform(2, 9)
        assert safe_distance(v_r, v_f, rho, a_max, b_min, b_max) == pytest.approx(
            _adrss_distance(v_r, v_f, rho, a_max, b_min, b_max), abs=1e-6)


def test_the_shields_rule_is_never_laxer_than_rss_and_says_where_it_is_stricter():
    """Same assumptions (no acceleration in the response, the follower brakes at b_f, the leader at b_l): equal when
    the follower brakes no harder than the leader (the stopping points decide); stricter otherwise, because the
    closest approach then comes before both stand, which RSS's stopping-point difference misses."""
    rng = np.random.default_rng(4)
    stricter = []
    for _ in range(2000):
        v_f, v_l, rho = rng.uniform(0, 35), rng.uniform(0, 35), rng.uniform(0.0, 1.0)
        b_f, b_l = rng.uniform(2, 9), rng.uniform(2, 9)
        ours, theirs = closing_distance(v_f, v_l, rho, b_f, b_l), safe_distance(v_f, v_l, rho, 0.0, b_f, b_l)
        assert ours >= theirs - 1e-9
        if b_f <= b_l:
            assert ours == pytest.approx(theirs, abs=1e-9)
        else:
            stricter.append(ours - theirs)
    assert max(stricter) > 10.0  # up to 17.8 m here: a follower braking hard behind a leader braking gently
    # (31 -> 22.7 m/s, 5 vs 2.2 m/s^2: it closes in before the leader stands, which the stopping points miss)
    v_f, v_l = 25.0, 20.0  # the shield's own case: a CAV (8) behind an HDV (6), 0.2 s: all but equal
    gap = closing_distance(v_f, v_l, S.response_hdv, S.cav_brake_max, S.hdv_brake_max)
    rss = safe_distance(v_f, v_l, S.response_hdv, 0.0, S.cav_brake_max, S.hdv_brake_max)
    assert rss == pytest.approx(25 * 0.2 + 25**2 / 16 - 20**2 / 12) and 0 <= gap - rss < 0.01  # 10.73 m


def test_the_metric_counts_the_steps_closer_than_rss():
    # a CAV at 25 m/s 30 m behind an HDV at 20 m/s (bumper gap 25 m): RSS with the CAV accelerating at 5 m/s^2 for
    # 0.2 s needs 5.1 + 0.1 + 26.27^2 / 16 - 20^2 / 12 = 15.2 m: safe; at 12 m behind (gap 7 m): a violation
    def trace(dx):
        x = np.array([[0.0, dx]])
        return Trace(x=x, y=np.zeros_like(x), vx=np.array([[25.0, 20.0]]), lane=np.ones((1, 2), int),
                     crashed=np.zeros((1, 2), bool), active=np.array([[True, False]]),
                     role=np.array([ROLE_CAV, ROLE_HDV]), length=np.full(2, 5.0), cav_cols=np.array([0]))

    assert not violations(trace(30.0), S, 1 / 15)[0] and violations(trace(12.0), S, 1 / 15)[0]
    assert violation_share(trace(12.0), S, 1 / 15) == 1.0


def test_a_car_drifting_in_from_the_next_lane_is_a_violation_only_alongside():
    """An HDV one lane to the right (4 m between centres: 2 m between the bodies) drifting toward the member at
    vy: laterally unsafe from about 1.7 m/s (0.2 s response, 0.2 / 0.8 m/s^2, 0.1 m); a violation only while the
    two are also longitudinally unsafe (alongside), never for the lateral distance alone."""
    dt = 1 / 15

    def trace(dx, vy, y_hdv=4.0):
        t = np.arange(3)[:, None] * dt
        x = np.hstack([25.0 * t, dx + 25.0 * t])
        y = np.hstack([np.zeros_like(t), y_hdv - vy * t])
        return Trace(x=x, y=y, vx=np.full(x.shape, 25.0), lane=np.zeros(x.shape, int),
                     crashed=np.zeros(x.shape, bool), active=np.array([[True, False]] * 3),
                     role=np.array([ROLE_CAV, ROLE_HDV]), length=np.full(2, 5.0), cav_cols=np.array([0]))

    need = safe_lateral_distance(0.0, -2.5, S.response_hdv, S.rear_response)  # member left, HDV moving left
    assert need == pytest.approx(LAT_MARGIN + 0.2 * 0.0 + 0.5 * LAT_ACCEL_MAX * 0.04 + 0.04 ** 2 / (2 * LAT_BRAKE_MIN)
                                 + 2.5 * 0.2 + 0.5 * LAT_ACCEL_MAX * 0.04 + 2.54 ** 2 / (2 * LAT_BRAKE_MIN))
    assert violations(trace(2.0, 2.5), S, dt).all()  # alongside, drifting in fast
    assert not violations(trace(2.0, 0.0), S, dt).any()  # alongside, keeping its lane
    assert not violations(trace(60.0, 2.5), S, dt).any()  # drifting in, far ahead: longitudinally safe
    assert not violations(trace(2.0, -2.5), S, dt).any()  # alongside, drifting away
    assert violations(trace(2.0, 0.0, y_hdv=0.5), S, dt).all()  # in the member's lane, alongside: contact
