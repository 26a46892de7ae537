"""world.metrics: the flow ahead of the platoon (traffic_ahead_speed, lane_flow_bound), the reference for its speed."""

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


def test_lane_flow_bound_is_the_fastest_lanes_pace_ahead():
    """Three lanes: lane 0 led by a car at 18 m/s (a slower one farther ahead does not count), lane 1 by a stalled
    car (0), lane 2 empty within range (a car beyond it does not count): the bound is the CAVs' top speed; with a
    car at 22 m/s in lane 2 it is 22, and a crashed car there stands (0): 18."""
    from world.metrics import AHEAD_RANGE, ROLE_CAV, ROLE_HDV, ROLE_STALLED, TOP_SPEED, lane_flow_bound

    def trace(lane2_x, crashed=False):
        x = np.array([[0.0, -10.0, 40.0, 90.0, 60.0, lane2_x, -20.0]])
        vx = np.array([[20.0, 20.0, 18.0, 10.0, 0.0, 22.0, 40.0]])
        lane = np.array([[0, 0, 0, 0, 1, 2, 2]])
        tr = Trace(x=x, y=np.zeros_like(x), vx=vx, lane=lane, crashed=np.zeros(x.shape, bool),
                   active=np.array([[True, True] + [False] * 5]),
                   role=np.array([ROLE_CAV, ROLE_CAV, ROLE_HDV, ROLE_HDV, ROLE_STALLED, ROLE_HDV, ROLE_HDV]),
                   length=np.full(7, 5.0), cav_cols=np.array([0, 1]))
        tr.crashed[:, 5] = crashed
        return tr

    assert lane_flow_bound(trace(AHEAD_RANGE + 10.0)) == TOP_SPEED  # the car 20 m behind at 40 m/s: not ahead
    assert lane_flow_bound(trace(70.0)) == 22.0
    assert lane_flow_bound(trace(70.0, crashed=True)) == 18.0
    tr = trace(70.0)
    tr.active[:] = False
    assert np.isnan(lane_flow_bound(tr))  # no member active: no step counts
