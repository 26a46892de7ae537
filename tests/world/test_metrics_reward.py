import numpy as np
import pytest

from world.metrics import (
    FORMATION_GAP,
    ROLE_CAV,
    ROLE_HDV,
    ROLE_STALLED,
    PET_CAP,
    TTC_CAP,
    Trace,
    aggregate,
    episode_metrics,
    pet_events,
    platoon_gaps,
    ttc_ahead,
)
from world.reward import platoon_reward
from world.scenario_config import RewardWeights
from world.shield import DEFAULT_SHIELD


def make_trace(x, vx, lane, role, crashed=None, length=5.0):
    x = np.atleast_2d(np.asarray(x, float))
    t, m = x.shape
    vx = np.broadcast_to(np.asarray(vx, float), (t, m)).copy()
    lane = np.broadcast_to(np.asarray(lane, int), (t, m)).copy()
    role = np.asarray(role, int)
    crashed = np.zeros((t, m), bool) if crashed is None else np.asarray(crashed, bool)
    cav = np.flatnonzero(role == ROLE_CAV)
    active = np.zeros((t, m), bool)
    active[:, cav] = True
    return Trace(x=x, y=np.zeros_like(x), vx=vx, lane=lane, crashed=crashed, active=active, role=role,
                 length=np.full(m, length), cav_cols=cav)


def test_hand_computed_metrics():
    # CAVs at 100 (v 20) and 85 (v 22); HDV ahead at 130 (v 15); HDV behind at 60 (v 30); all lane 1
    tr = make_trace([[100, 85, 130, 60]], [20, 22, 15, 30], [1, 1, 1, 1],
                    [ROLE_CAV, ROLE_CAV, ROLE_HDV, ROLE_HDV])
    m = episode_metrics(tr)
    assert m["avg_speed"] == pytest.approx(21.0)
    # HWD over the followers: CAV1 -> CAV0: 15 - 5 = 10; the leader's gap to the HDV at 130: 30 - 5 = 25
    assert m["avg_headway"] == pytest.approx(10.0)
    assert m["leader_gap"] == pytest.approx(25.0)
    assert m["cohesion"] == 1.0  # one lane, 10 m <= FORMATION_GAP
    # TTC: CAV0 vs HDV ahead: 25 / 5 = 5 s; HDV behind vs CAV1: gap 20, closing 8 -> 2.5 s
    assert m["min_ttc"] == pytest.approx(2.5)
    # DRAC: CAV0: 5^2 / (2*25) = 0.5; CAV1 behind CAV0: closing 2, gap 10 -> 0.2
    assert m["max_drac"] == pytest.approx(0.5)
    assert m["collision"] is False and m["passed"] is True


def test_headway_follows_platoon_order_across_lanes_and_cohesion_needs_one_close_lane():
    # step 0: CAVs at 100, 80 (lane 1) and 120 (lane 2, ahead of the others): order 120, 100, 80
    # step 1: all in lane 1 at 100, 87, 74 (8 m gaps); step 2: the same, the tail 30 m back
    x = [[100, 80, 120, 200], [100, 87, 74, 200], [100, 87, 52, 200]]
    lane = [[1, 1, 2, 1], [1, 1, 1, 1], [1, 1, 1, 1]]
    tr = make_trace(x, 25, lane, [ROLE_CAV, ROLE_CAV, ROLE_CAV, ROLE_HDV])
    gaps, one_lane = platoon_gaps(tr)
    assert gaps.tolist() == [[15.0, 15.0], [8.0, 8.0], [8.0, 30.0]]
    assert one_lane.tolist() == [False, True, True]
    m = episode_metrics(tr)
    assert m["avg_headway"] == pytest.approx((15 + 15 + 8 + 8 + 8 + 30) / 6)
    assert 30.0 > FORMATION_GAP and m["cohesion"] == pytest.approx(1 / 3)
    # leader gap: the frontmost member (x 120 in lane 2: nothing ahead; then x 100 -> HDV at 200: 95 m)
    assert m["leader_gap"] == pytest.approx(95.0)


def test_a_broken_member_leaves_the_order():
    tr = make_trace([[100, 87, 74]], 25, [1, 1, 1], [ROLE_CAV] * 3)
    tr.active[0, 1] = False
    gaps, _ = platoon_gaps(tr)
    assert gaps[0, 0] == pytest.approx(21.0) and np.isnan(gaps[0, 1])


def test_other_lanes_and_cav_pairs_do_not_count_for_ttc():
    tr = make_trace([[100, 90, 110]], [30, 35, 10], [1, 1, 2], [ROLE_CAV, ROLE_CAV, ROLE_HDV])
    m = episode_metrics(tr)
    assert m["min_ttc"] == TTC_CAP  # only a CAV-CAV closing pair in lane 1
    assert m["max_drac"] == pytest.approx(25 / 10)


def test_collision_and_pass_with_hazard():
    x = np.array([[100.0, 80.0, 300.0], [320.0, 310.0, 300.0]])
    tr = make_trace(x, [20, 20, 0], [1, 1, 1], [ROLE_CAV, ROLE_CAV, ROLE_STALLED])
    assert episode_metrics(tr, hazard_x=295.0, hazard_end_x=305.0)["passed"] is True
    # one member still before the hazard while moving -> not passed
    x2 = np.array([[100.0, 80.0, 300.0], [320.0, 250.0, 300.0]])
    tr2 = make_trace(x2, [20, 20, 0], [1, 1, 1], [ROLE_CAV, ROLE_CAV, ROLE_STALLED])
    assert episode_metrics(tr2, hazard_x=295.0, hazard_end_x=305.0)["passed"] is False
    # a safe halt before the hazard counts as a pass
    tr3 = make_trace(x2, [[20, 20, 0], [0.0, 0.2, 0]], [1, 1, 1], [ROLE_CAV, ROLE_CAV, ROLE_STALLED])
    assert episode_metrics(tr3, hazard_x=295.0, hazard_end_x=305.0)["passed"] is True
    crashed = np.array([[False, False, False], [True, False, True]])
    tr4 = make_trace(x, [20, 20, 0], [1, 1, 1], [ROLE_CAV, ROLE_CAV, ROLE_STALLED], crashed=crashed)
    m4 = episode_metrics(tr4, hazard_x=295.0)
    assert m4["collision"] is True and m4["passed"] is False


def test_cleared_is_beyond_the_hazard_and_the_outcome_says_what_happened():
    roles = [ROLE_CAV, ROLE_CAV, ROLE_STALLED]
    x = np.array([[100.0, 80.0, 300.0], [200.0, 190.0, 300.0], [320.0, 310.0, 300.0]])
    m = episode_metrics(make_trace(x, [20, 20, 0], [1, 1, 1], roles), hazard_x=295.0, hazard_end_x=305.0,
                        frequency=10.0)
    assert m["passed"] and m["cleared"] and m["outcome"] == "cleared the hazard at 0.2 s, no collision in 0.3 s"
    # halted before the hazard from the second step on: a pass, not cleared
    halt = np.array([[100.0, 80.0, 300.0], [280.0, 270.0, 300.0], [280.0, 270.0, 300.0]])
    vx = [[20, 20, 0], [0.1, 0.2, 0], [0.0, 0.0, 0]]
    m = episode_metrics(make_trace(halt, vx, [1, 1, 1], roles), hazard_x=295.0, hazard_end_x=305.0, frequency=10.0)
    assert m["passed"] and not m["cleared"]
    assert m["outcome"] == "halted behind the hazard from 0.1 s to the end (0.3 s): a safe halt, not cleared"
    # one member beyond, the other not: neither cleared nor a halt
    part = np.array([[100.0, 80.0, 300.0], [320.0, 250.0, 300.0]])
    m = episode_metrics(make_trace(part, [20, 20, 0], [1, 1, 1], roles), hazard_x=295.0, hazard_end_x=305.0)
    assert not m["cleared"] and m["outcome"].startswith("still short of the hazard")
    crashed = np.array([[False, False, False], [True, False, True]])
    m = episode_metrics(make_trace(part, [20, 20, 0], [1, 1, 1], roles, crashed=crashed), hazard_x=295.0)
    assert not m["cleared"] and m["outcome"].startswith("collision at 0.1 s")
    assert "member 0 with a stalled vehicle: " in m["outcome"]  # who, with what, and the attribution's reason
    free = episode_metrics(make_trace(x[:, :2], [20, 20], [1, 1], roles[:2]))
    assert free["cleared"] and free["outcome"].startswith("no hazard ahead")


def test_aggregate():
    eps = [dict(collision=True, passed=False, avg_speed=20, avg_headway=10, min_ttc=2, max_drac=1),
           dict(collision=False, passed=True, avg_speed=22, avg_headway=12, min_ttc=4, max_drac=3)]
    a = aggregate(eps)
    assert a["collision_rate"] == 0.5 and a["pass_rate"] == 0.5 and a["avg_speed"] == 21.0


def test_reward_terms_on_hand_built_state():
    w = RewardWeights(collision=5, lane=-0.1, speed=0.4, accel=0.1, lanes_used=0.2, headway=0.02,
                      speed_sync=0.05, v_min=20, v_max=30, a_max=5, target_gap=8)
    # three CAVs: x 100, 87, 74 (gaps 8 m), lane 1 centred (y 4), speeds 25, 25, 28, accel 0, 2.5, -5
    t = platoon_reward(crashed=[False, False, True], y=[4.0, 5.0, 4.0], lane_center_y=[4.0, 4.0, 4.0],
                       speed=[25, 25, 28], accel=[0, 2.5, -5], x=[100, 87, 74], lane=[1, 1, 2],
                       length=[5, 5, 5], n_lanes=3, w=w)
    assert t.r_c.tolist() == [0, 0, -1]
    assert t.r_l == pytest.approx([-1.0, -np.cos(np.pi / 4), -1.0])
    assert t.r_f == pytest.approx([0.5, 0.5, 0.8])
    assert t.r_a == pytest.approx([1.0, 0.5, 0.0])
    assert t.r_m == pytest.approx(1 - 2 / 3)
    assert t.r_h == pytest.approx(0.0)
    # speed synchronisation: mean |v_i - vbar| with vbar = 26 m/s, the mean speed: (1 + 1 + 2) / 3
    assert t.r_s == pytest.approx(-(1 + 1 + 2) / 3)
    r_ind = 5 * t.r_c + -0.1 * t.r_l + 0.4 * t.r_f + 0.1 * t.r_a
    assert t.r_ind == pytest.approx(r_ind)
    assert t.r_sys == pytest.approx(0.2 * (1 / 3) + 0.05 * t.r_s)
    assert t.r_global == pytest.approx(r_ind.mean() + t.r_sys)


def test_headway_term_uses_gap_to_target():
    w = RewardWeights(target_gap=8.0)
    t = platoon_reward(crashed=[False] * 3, y=[4] * 3, lane_center_y=[4] * 3, speed=[25] * 3, accel=[0] * 3,
                       x=[100, 85, 68], lane=[1] * 3, length=[5] * 3, n_lanes=3, w=w)
    # gaps 10 and 12 -> |2| and |4| -> -3
    assert t.r_h == pytest.approx(-3.0)


def crash_trace(x, y, vx, role, crash_step):
    """(T, M) arrays; every entity crashes at ``crash_step`` (the pair in contact)."""
    x, y, vx = (np.asarray(a, float) for a in (x, y, vx))
    t, m = x.shape
    crashed = np.zeros((t, m), bool)
    crashed[crash_step:] = True
    role = np.asarray(role, int)
    cav = np.flatnonzero(role == ROLE_CAV)
    active = np.zeros((t, m), bool)
    active[:, cav] = True
    return Trace(x=x, y=y, vx=vx, lane=np.round(y / 4.0).astype(int), crashed=crashed, active=active, role=role,
                 length=np.full(m, 5.0), cav_cols=cav)


def straight(x0, v, steps=31, dt=1 / 15):
    return x0 + v * dt * np.arange(steps)


def test_collisions_are_attributed():
    from world.metrics import attribute_collisions

    t = np.arange(31)
    # the CAV (25 m/s) runs into a 15 m/s HDV ahead in its lane, which never braked
    cav, hdv = straight(0.0, 25.0), straight(25.0, 15.0)  # centres 5 m apart at step 30
    tr = crash_trace(np.c_[cav, hdv], np.zeros((31, 2)), np.c_[np.full(31, 25.0), np.full(31, 15.0)],
                     [ROLE_CAV, ROLE_HDV], 30)
    (rec,) = attribute_collisions(tr, 15, DEFAULT_SHIELD)
    assert rec["at_fault"] and rec["partner"] == 1 and rec["reason"] == "ran into a vehicle ahead"
    assert episode_metrics(tr)["collision_at_fault"] is True
    # an HDV from behind runs into the CAV: rear-ended, not at fault
    tr = crash_trace(np.c_[straight(25.0, 15.0), straight(0.0, 25.0)], np.zeros((31, 2)),
                     np.c_[np.full(31, 15.0), np.full(31, 25.0)], [ROLE_CAV, ROLE_HDV], 30)
    assert attribute_collisions(tr, 15, DEFAULT_SHIELD)[0]["reason"] == "rear-ended"
    assert not episode_metrics(tr)["collision_at_fault"]
    # an HDV moves from the next lane into the CAV beside it: no gap, not at fault
    y_hdv = 4.0 - 2.5 * t / 30
    tr = crash_trace(np.c_[straight(0.0, 25.0), straight(1.0, 25.0)], np.c_[np.zeros(31), y_hdv],
                     np.full((31, 2), 25.0), [ROLE_CAV, ROLE_HDV], 30)
    assert attribute_collisions(tr, 15, DEFAULT_SHIELD)[0]["at_fault"] is False
    # the HDV ahead brakes at 9 m/s^2, beyond the 6 assumed: not at fault
    v_hdv = np.maximum(25.0 - 9.0 * t / 15, 0.0)
    x_hdv = 14.0 + np.concatenate([[0.0], np.cumsum(v_hdv[:-1] / 15)])
    tr = crash_trace(np.c_[straight(0.0, 25.0), x_hdv], np.zeros((31, 2)), np.c_[np.full(31, 25.0), v_hdv],
                     [ROLE_CAV, ROLE_HDV], 21)  # the gap closes after 1.4 s
    assert attribute_collisions(tr, 15, DEFAULT_SHIELD)[0]["reason"] == "HDV braked beyond the assumed maximum"
    # two mates: at fault
    tr = crash_trace(np.c_[straight(10.0, 20.0), straight(0.0, 25.0)], np.zeros((31, 2)),
                     np.c_[np.full(31, 20.0), np.full(31, 25.0)], [ROLE_CAV, ROLE_CAV], 30)
    assert all(r["at_fault"] for r in attribute_collisions(tr, 15, DEFAULT_SHIELD))


def test_max_drac_stops_at_the_first_contact():
    # closing at 10 m/s; the gap shrinks to 1e-6 m at contact: DRAC over the steps before stays physical
    x_lead = np.array([20.0, 15.0, 10.0, 5.0 + 1e-6, 5.0 + 1e-6])
    tr = crash_trace(np.c_[np.zeros(5), x_lead], np.zeros((5, 2)), np.c_[np.full(5, 10.0), np.zeros(5)],
                     [ROLE_CAV, ROLE_STALLED], 3)
    m = episode_metrics(tr)
    assert m["max_drac"] == pytest.approx(10.0**2 / (2 * 5.0))  # the gap of 5 m two steps before contact


def test_capped_errors_bound_the_step_and_a_crash_never_pays():
    paper = RewardWeights()
    capped = RewardWeights(collision=20, gap_error_cap=20, speed_error_cap=5)
    far = dict(crashed=[False, False], y=[4.0, 4.0], lane_center_y=[4.0, 4.0], speed=[25, 5], accel=[0, 0],
               x=[500, 100], lane=[1, 1], length=[5, 5], n_lanes=3)
    assert platoon_reward(**far, w=paper).r_h == pytest.approx(-387.0)
    assert platoon_reward(**far, w=capped).r_h == -20.0 and platoon_reward(**far, w=capped).r_s == -5.0
    lo, hi = capped.step_bounds(3, 8.0)
    assert lo == pytest.approx(-0.71) and hi == pytest.approx(0.1 + 0.4 + 0.1 + 0.2 * 2 / 3)
    assert platoon_reward(**far, w=capped).r_global >= lo
    assert paper.step_bounds(3, 8.0)[0] == -np.inf and paper.crash_margin(3, 3, 0.8, 8.0) == -np.inf
    assert capped.crash_margin(3, 3, 0.8, 8.0) == pytest.approx(-0.71 / 0.2 - hi + 20 / 3)
    assert capped.crash_margin(3, 3, 0.8, 8.0) > 0 > capped.crash_margin(5, 3, 0.8, 8.0)
    assert RewardWeights(collision=5, gap_error_cap=20, speed_error_cap=5).crash_margin(3, 3, 0.8, 8.0) < 0


def test_ttc_term_warns_a_member_closing_in_and_counts_in_the_crash_margin():
    # rows: member 0 at x 0 closing 10 m/s on an HDV 25 m ahead (gap 20 m: TTC 2 s), member 1 in another lane
    # behind a faster car (not closing), member 2 alone in its lane
    x, vx = np.array([0.0, 0.0, 50.0, 25.0, 10.0]), np.array([25.0, 25.0, 25.0, 15.0, 30.0])
    lane = np.array([1, 0, 2, 1, 0])
    one = Trace(x=x[None], y=lane[None] * 4.0, vx=vx[None], lane=lane[None], crashed=np.zeros((1, 5), bool),
                active=np.array([[True] * 3 + [False] * 2]), role=np.array([ROLE_CAV] * 3 + [ROLE_HDV] * 2),
                length=np.full(5, 5.0), cav_cols=np.arange(3))
    ttc = ttc_ahead(one)[0]
    assert ttc[0] == pytest.approx(2.0) and ttc[1] == np.inf and ttc[2] == np.inf
    w = RewardWeights(collision=400, gap_error_cap=20, speed_error_cap=5, ttc=0.5, ttc_horizon=3.0)
    state = dict(crashed=[False] * 3, y=[4.0, 0.0, 8.0], lane_center_y=[4.0, 0.0, 8.0], speed=[25, 25, 25],
                 accel=[0, 0, 0], x=[0, 0, 50], lane=[1, 0, 2], length=[5] * 3, n_lanes=3)
    t = platoon_reward(**state, w=w, ttc=ttc)
    assert t.r_t == pytest.approx([-1 / 3, 0.0, 0.0])
    plain = platoon_reward(**state, w=RewardWeights(collision=400, gap_error_cap=20, speed_error_cap=5))
    assert plain.r_t is None and "r_T" not in plain.as_dict()
    assert t.r_ind == pytest.approx(plain.r_ind + 0.5 * np.array([-1 / 3, 0.0, 0.0]))
    assert w.step_bounds(3, 8.0)[0] == pytest.approx(-0.71 - 0.5)
    assert w.crash_margin(3, 3, 0.99, 8.0) > 0 > RewardWeights(collision=250, gap_error_cap=20, speed_error_cap=5,
                                                               ttc=0.5).crash_margin(3, 3, 0.99, 8.0)
    with pytest.raises(ValueError, match="ttc"):
        platoon_reward(**state, w=w)


def test_pet_of_a_cut_in_by_hand():
    # an HDV cuts into the CAV's lane at step 1 (from lane 0 to 1); the CAV drives 20 m/s from 100 m, the HDV 15 m/s
    # from 130 m: at that step the HDV's rear is at 128.5 m, the CAV's front at 103.83 m, 24.67 m at 20 m/s
    steps = 40
    t = np.arange(steps) / 15.0
    x = np.stack([100 + 20 * t, 130 + 15 * t], axis=1)
    lanes = np.ones((steps, 2), int)
    lanes[0, 1] = 0
    tr = make_trace(x, np.stack([np.full(steps, 20.0), np.full(steps, 15.0)], axis=1), lanes, [ROLE_CAV, ROLE_HDV])
    (pet,) = pet_events(tr, 15.0)
    assert pet == pytest.approx(((130 + 15 / 15 - 2.5) - (100 + 20 / 15 + 2.5)) / 20.0, abs=1e-9)
    m = episode_metrics(tr)
    assert m["min_pet"] == pytest.approx(pet) and m["pet_conflicts"] == 1  # under SUMO's 2 s
    lanes[:, 1] = 1  # no lane change: no encroachment, the cap
    assert pet_events(make_trace(x, 20.0, lanes, [ROLE_CAV, ROLE_HDV]), 15.0) == []
    assert episode_metrics(make_trace(x, 20.0, lanes, [ROLE_CAV, ROLE_HDV]))["min_pet"] == PET_CAP
