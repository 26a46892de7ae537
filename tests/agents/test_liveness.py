"""Liveness: a platoon on a road without a hazard must not stand still for good."""

import numpy as np

from bench.runtime.inprocess import run_inprocess


# found by the real-time campaign: in flow_oscillation seed 5000 (waves_long) the platoon split across lanes in a
# wave and all three members stood from about 7 s to the end with their lanes clear ahead: the reformation had
# them CRUISE (keep 0 m/s), the leader halted mid lane change (it moves sideways only when it moves)
def test_a_split_platoon_starts_again_after_a_wave():
    s = run_inprocess("flow_oscillation", seed=5000, policy="tricod", keep_trace=True)
    tr = s["traces"][0]
    standing = (tr.vx[:, tr.cav_cols] < 0.5).all(axis=1)
    assert not standing[-150:].all(), "every member stood through the last 10 s"  # 150 steps at 15 Hz
    assert s["per_episode"][0]["avg_speed"] > 10.0 and np.isfinite(s["per_episode"][0]["traffic_ahead_speed"])
