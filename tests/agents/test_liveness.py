"""Liveness: a platoon on a road without a hazard must not stand still for good."""

import numpy as np
import pytest

from bench.runtime.inprocess import run_inprocess


@pytest.mark.xfail(strict=True, reason="known (found by the real-time campaign): in flow_oscillation seed 5000 "
                   "(waves_long) the platoon splits across lanes in a wave, then all three members stand from about "
                   "7 s to the end with their lanes clear ahead: the actor proposes CRUISE (keep 0 m/s) for two of "
                   "them, S2 keeps it (reforming every tick), the third follows by LQR")
def test_a_split_platoon_starts_again_after_a_wave():
    s = run_inprocess("flow_oscillation", seed=5000, policy="tricod", keep_trace=True)
    tr = s["traces"][0]
    standing = (tr.vx[:, tr.cav_cols] < 0.5).all(axis=1)
    assert not standing[-150:].all(), "every member stood through the last 10 s"  # 150 steps at 15 Hz
    assert s["per_episode"][0]["avg_speed"] > 10.0 and np.isfinite(s["per_episode"][0]["traffic_ahead_speed"])
