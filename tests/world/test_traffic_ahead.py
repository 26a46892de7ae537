"""world.metrics.traffic_ahead_speed: the flow ahead of the platoon, the reference for its average speed."""

import numpy as np

from world.metrics import Trace


def test_traffic_ahead_speed_is_the_flow_ahead_of_the_leader():
    from world.metrics import AHEAD_RANGE, traffic_ahead_speed

    # columns: two members (x 0 and -10), an HDV 50 m ahead at 20 m/s, one 50 m behind at 30, one beyond range at 5
    x = np.array([[0.0, -10.0, 50.0, -50.0, AHEAD_RANGE + 10.0]] * 2)
    vx = np.array([[25.0, 25.0, 20.0, 30.0, 5.0], [25.0, 25.0, 10.0, 30.0, 5.0]])
    tr = Trace(x=x, y=np.zeros_like(x), vx=vx, lane=np.zeros(x.shape, int), crashed=np.zeros(x.shape, bool),
               active=np.array([[True, True, False, False, False]] * 2), role=np.array([1, 1, 0, 0, 0]),
               length=np.full(5, 5.0), cav_cols=np.array([0, 1]))
    assert traffic_ahead_speed(tr) == 15.0  # only the HDV ahead within range: 20 then 10 m/s
    tr.crashed[:, 2] = True
    assert np.isnan(traffic_ahead_speed(tr))  # none ahead at any step
