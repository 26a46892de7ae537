"""The baselines' per-lane view (``baseline_obs: lanes``) read off a local observation built by hand."""

import numpy as np
import pytest

from world.observation import (
    GAP_CAP,
    LANE_FEATURES,
    V_RANGE,
    X_RANGE,
    global_features,
    lane_features,
)

Y_RANGE = 12.0  # 3 lanes of 4 m


def _local(ego_y, ego_v, others, k=6):
    """A (1, k, 6) local observation: ego absolute, others (dx, dy, dvx) relative, normalised as the world's."""
    obs = np.zeros((1, k, 6), dtype=np.float32)
    obs[0, 0] = (1, 1.0, ego_y / Y_RANGE, ego_v / V_RANGE, 0, 1)
    for r, (dx, dy, dvx) in enumerate(others, start=1):
        obs[0, r] = (1, dx / X_RANGE, dy / Y_RANGE, dvx / V_RANGE, 0, 0)
    return obs


def test_each_lane_names_its_nearest_body_ahead_and_behind_gap_and_closing_speed():
    # ego in the middle lane at 20 m/s; own lane: 20 m ahead (5 m/s slower), 40 m ahead, 15 m behind (2 m/s
    # faster); left lane: 30 m ahead; right lane: 12 m behind, at the ego's speed
    obs = _local(4.0, 20.0, [(20.0, 0.0, -5.0), (40.0, 0.2, 0.0), (-15.0, -0.3, 2.0), (30.0, -4.1, 1.0),
                             (-12.0, 3.9, 0.0)])
    f = lane_features(obs, lanes=3)[0]
    assert f.shape == (LANE_FEATURES,)
    assert f[:3] == pytest.approx([20 / 30, 0.5, 0.0])
    left, own, right = f[3:8], f[8:13], f[13:18]
    assert own == pytest.approx([1.0, 15 / 50, 0.5, 10 / 50, 0.2])  # the nearest ahead, not the one at 40 m
    assert left == pytest.approx([1.0, 25 / 50, -0.1, GAP_CAP, 0.0])  # nothing behind in sight
    assert right == pytest.approx([1.0, GAP_CAP, 0.0, 7 / 50, 0.0])


def test_a_lane_that_does_not_exist_reads_as_blocked_and_padding_rows_are_not_bodies():
    obs = _local(0.0, 10.0, [(300.0, 0.0, 0.0)])  # left-most lane; a body beyond the gap cap
    obs[0, 2] = (0, 0.05, 0.0, 0.0, 0, 0)  # a padding row (presence 0) 10 m ahead: not a body
    f = lane_features(obs, lanes=3)[0]
    assert np.all(f[3:8] == 0.0)  # no lane to the left
    assert f[8:13] == pytest.approx([1.0, GAP_CAP, 0.0, GAP_CAP, 0.0])
    assert global_features(np.repeat(obs, 3, axis=0), "lanes", 3).shape == (3 * LANE_FEATURES,)
    assert global_features(obs, "kinematics", 3).shape == (obs.size,)
