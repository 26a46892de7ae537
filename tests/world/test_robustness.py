"""The falsification property's robustness: negative exactly when a member touches something or its TTC is under
1 s; its terms normalised and computed by hand here."""

import numpy as np
import pytest

from world.metrics import ROLE_CAV, ROLE_HDV, Trace
from world.robustness import GAP_SCALE, TTC_MIN, TTC_SCALE, robustness, robustness_series


def trace(x, vx, crashed=None):
    """One CAV (column 0) and one HDV (column 1) in one lane, 5 m cars."""
    x = np.atleast_2d(np.asarray(x, float))
    t = len(x)
    vx = np.broadcast_to(np.asarray(vx, float), x.shape).copy()
    crashed = np.zeros(x.shape, bool) if crashed is None else np.asarray(crashed, bool)
    active = np.zeros(x.shape, bool)
    active[:, 0] = True
    return Trace(x=x, y=np.zeros_like(x), vx=vx, lane=np.ones(x.shape, int), crashed=crashed, active=active,
                 role=np.array([ROLE_CAV, ROLE_HDV]), length=np.full(2, 5.0), cav_cols=np.array([0]))


def test_each_term_by_hand():
    # HDV 30 m ahead (bumper gap 25 m), closing at 5 m/s: TTC 5 s -> (5 - 1) / 5 = 0.8 against 25 / 10 = 2.5
    assert robustness(trace([[0.0, 30.0]], [25.0, 20.0])) == pytest.approx((5.0 - TTC_MIN) / TTC_SCALE)
    # not closing: the gap alone, 2.5
    assert robustness(trace([[0.0, 30.0]], [20.0, 25.0])) == pytest.approx(25.0 / GAP_SCALE)
    # 8 m of bumper gap closing at 10 m/s: TTC 0.8 s < 1 s -> negative
    r = robustness(trace([[0.0, 13.0]], [30.0, 20.0]))
    assert r == pytest.approx((0.8 - TTC_MIN) / TTC_SCALE) and r < 0


def test_negative_exactly_when_the_property_fails():
    rng = np.random.default_rng(0)
    for _ in range(300):
        gap, closing = rng.uniform(-2, 40), rng.uniform(-10, 20)
        tr = trace([[0.0, gap + 5.0]], [20.0 + closing, 20.0])
        ttc = max(gap, 0.0) / closing if closing > 0 else np.inf
        fails = gap < 0 or ttc < TTC_MIN
        assert (robustness(tr) < 0) == fails, (gap, closing)
    crashed = np.array([[False, False], [True, True]])
    tr = trace([[0.0, 60.0], [0.0, 60.0]], [20.0, 20.0], crashed)  # a contact counts whatever the gaps say
    assert list(robustness_series(tr) < 0) == [False, True]


def test_a_platoon_mate_close_ahead_is_not_a_violation():
    tr = trace([[0.0, 9.0]], [25.0, 20.0])
    tr.role[1] = ROLE_CAV  # a mate 4 m ahead at formation speed: it cooperates (the shield's mate rule)
    assert robustness(tr) == np.inf
