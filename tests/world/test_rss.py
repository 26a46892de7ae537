"""RSS as an independent oracle: our safe distance equals ad-rss's (the reference implementation), the shield's
stopping rule is never laxer than RSS's on the same assumptions (by how much it is stricter, and why), and the
metric counts the steps where a member is closer than RSS allows."""

import numpy as np
import pytest

from world.metrics import ROLE_CAV, ROLE_HDV, Trace
from world.rss import safe_distance, violation_share, violations
from world.shield import DEFAULT_SHIELD as S
from world.shield import closing_distance


def _adrss_distance(v_rear, v_front, rho, a_max, b_min, b_max):
    ad_rss = pytest.importorskip("ad_rss")
    P, C, W = ad_rss.physics, ad_rss.rss.core, ad_rss.rss.world

    def obj(v, brake_min, brake_max, accel_max):
        o = C.RelativeObjectState()
        o.object_type = W.ObjectType.OtherVehicle
        d = o.dynamics
        d.alpha_lon.accel_max, d.alpha_lon.brake_max = P.Acceleration(accel_max), P.Acceleration(-brake_max)
        d.alpha_lon.brake_min = d.alpha_lon.brake_min_correct = P.Acceleration(-brake_min)
        d.alpha_lat.accel_max, d.alpha_lat.brake_min = P.Acceleration(0.2), P.Acceleration(-0.8)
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
        so.velocity.speed_lat_min = so.velocity.speed_lat_max = P.Speed(0.0)
        so.distance_to_enter_intersection = so.distance_to_leave_intersection = P.Distance(1000.0)
        so.is_in_correct_lane = True
        return o

    out = P.Distance(0.0)
    assert ad_rss.rss.structured.calculateSafeLongitudinalDistanceSameDirection(
        obj(v_front, b_max, b_max, a_max), obj(v_rear, b_min, b_min, a_max), out)
    return out.mDistance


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

    assert not violations(trace(30.0), S)[0] and violations(trace(12.0), S)[0]
    assert violation_share(trace(12.0), S) == 1.0
