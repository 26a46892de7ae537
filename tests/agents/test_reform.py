"""Cohesion in S2, reformation, and standing hazards across lanes, on small hand-built scenes."""

import numpy as np
import pytest

from agents.tricod.fsm import PlatoonFSM
from agents.lqr import FormationController, LQRConfig, closing_speed
from agents.tricod.reform import cohere_probs, rejoin_probs
from agents.tricod.decision import AgentProposal, Decider
from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, RIGHT
from world.observation import V_RANGE, X_RANGE
from agents.tricod.scene_columns import FIELDS_B, FIELDS_F, FIELDS_I
from agents.tricod.twin import TwinScene
from agents.tricod.twin_kernel import KIND_CAV, KIND_HDV, KIND_STATIC
from world.shield import DEFAULT_SHIELD

DRL_CHANGE_LEFT = np.array([0.6, 0.1, 0.1, 0.1, 0.1])  # the actor's favourite: a lane change to the left


def scene(vehicles, askew=None) -> TwinScene:
    """``vehicles``: (x, lane, speed, cav_index or -1) each; lanes 4 m wide, IDM parameters of an HDV.
    ``askew``: (x, y, heading) of a crashed car standing across lanes, appended last."""
    if askew is not None:
        vehicles = list(vehicles) + [(askew[0], 0, 0.0, -1)]
    n = len(vehicles)
    a = {k: np.zeros(n) for k in FIELDS_F}
    a.update({k: np.zeros(n, dtype=np.int64) for k in FIELDS_I})
    a.update({k: np.zeros(n, dtype=bool) for k in FIELDS_B})
    for i, (x, lane, v, cav) in enumerate(vehicles):
        a["x"][i], a["y"][i], a["speed"][i], a["target_speed"][i] = x, 4.0 * lane, v, v
        a["lane"][i] = a["target_lane"][i] = lane
        a["cav_index"][i], a["kind"][i], a["vid"][i] = cav, KIND_CAV if cav >= 0 else KIND_HDV, i
    a["length"][:], a["width"][:] = 5.0, 2.0
    a["a"][:], a["b"][:], a["t_wanted"][:], a["s0"][:], a["delta"][:], a["acc_max"][:] = 3.0, -5.0, 1.5, 10.0, 4.0, 6.0
    if askew is not None:
        a["y"][-1], a["heading"][-1], a["crashed"][-1] = askew[1], askew[2], True
        a["lane"][-1] = a["target_lane"][-1] = int(np.floor(askew[1] / 4.0 + 0.5))
    return TwinScene(a, n_lanes=3)


def _fsm(sc) -> PlatoonFSM:
    fsm = PlatoonFSM()
    fsm.update(sc)
    return fsm


def test_followers_follow_their_leader_and_do_not_split_off():
    sc = scene([(100.0, 1, 25.0, 0), (88.0, 1, 25.0, 1), (76.0, 2, 25.0, 2)])
    p = cohere_probs(sc, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(sc))
    # the leader's lane is clear: it keeps it (its lane changes ranked last); the follower in the
    # leader's lane keeps it; the one in another lane changes toward the leader's first
    assert p.argmax(axis=1).tolist() == [ACCELERATE, ACCELERATE, LEFT]
    assert set(np.argsort(-p[0])[-2:]) == {LEFT, RIGHT} and set(np.argsort(-p[1])[-2:]) == {LEFT, RIGHT}
    assert np.argsort(-p[2])[-1] == RIGHT  # away from the leader: last
    # a slow car 20 m ahead of the leader: its lane is not clear, the actor's lane change stays first
    slow = scene([(100.0, 1, 25.0, 0), (88.0, 1, 25.0, 1), (76.0, 1, 25.0, 2), (125.0, 1, 15.0, -1)])
    assert cohere_probs(slow, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(slow)).argmax(axis=1).tolist()[0] == LEFT


def test_reformation_goes_to_the_lane_of_the_majority_when_it_is_clear():
    # the leader alone in lane 2, both followers in lane 1 (clear ahead): the leader goes back
    sc = scene([(100.0, 2, 25.0, 0), (88.0, 1, 25.0, 1), (76.0, 1, 25.0, 2)])
    fsm = _fsm(sc)
    assert fsm.last_threat == "split"
    # (lanes are numbered from the left); member 1 drops back to let it in, member 2 keeps its gap
    assert rejoin_probs(sc, fsm).argmax(axis=1).tolist() == [LEFT, DECELERATE, CRUISE]
    # lane 1 blocked by a standing car 40 m ahead of the followers: they join the leader's lane instead
    blocked = scene([(100.0, 2, 25.0, 0), (88.0, 1, 25.0, 1), (76.0, 1, 25.0, 2), (133.0, 1, 0.0, -1)])
    assert rejoin_probs(blocked, _fsm(blocked)).argmax(axis=1).tolist() == [CRUISE, RIGHT, RIGHT]


def test_a_merging_member_falls_back_to_its_slot_and_a_mate_opens_the_gap():
    # member 2 (lane 2) beside an HDV in the target lane 1 at the same speed: it changes lane if it
    # can, else it drops back (decelerate before cruise) to get behind it
    sc = scene([(100.0, 1, 25.0, 0), (88.0, 1, 25.0, 1), (60.0, 2, 25.0, 2), (61.0, 1, 25.0, -1)])
    p = rejoin_probs(sc, _fsm(sc))
    assert np.argsort(-p[2])[:2].tolist() == [LEFT, DECELERATE]
    # member 1 in the target lane with a member merging just ahead of it: it drops back to open the gap
    sc = scene([(100.0, 1, 25.0, 0), (80.0, 1, 25.0, 1), (86.0, 2, 25.0, 2)])
    p = rejoin_probs(sc, _fsm(sc))
    assert p.argmax(axis=1).tolist() == [CRUISE, DECELERATE, LEFT]
    # ... also when the merging member is slower (stuck in a blocked lane, it can only merge into a held gap)
    sc = scene([(100.0, 1, 25.0, 0), (80.0, 1, 25.0, 1), (86.0, 2, 5.0, 2)])
    assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist()[1] == DECELERATE
    # spread beyond the join gap: the leader waits, the member behind the gap closes up
    sc = scene([(100.0, 1, 25.0, 0), (30.0, 1, 25.0, 1), (18.0, 1, 25.0, 2)])
    fsm = _fsm(sc)
    assert fsm.last_threat == "spread"
    assert rejoin_probs(sc, fsm).argmax(axis=1).tolist() == [DECELERATE, ACCELERATE, CRUISE]


def test_a_merging_member_beside_a_mate_that_opens_the_gap_does_not_drop_back_too():
    # member 2 (lane 2) overlaps member 1 in the target lane 1, 2 m ahead of it: member 1 drops back to open the
    # gap, member 2 keeps its speed (were both to yield they would halt side by side: TA seed 7238, development)
    sc = scene([(100.0, 1, 25.0, 0), (80.0, 1, 25.0, 1), (82.0, 2, 25.0, 2)])
    p = rejoin_probs(sc, _fsm(sc))
    assert p.argmax(axis=1).tolist()[1] == DECELERATE
    assert np.argsort(-p[2])[:2].tolist() == [LEFT, CRUISE]
    # beside an HDV instead, it still drops back behind it
    sc = scene([(100.0, 1, 25.0, 0), (50.0, 1, 25.0, 1), (82.0, 2, 25.0, 2), (80.0, 1, 25.0, -1)])
    assert np.argsort(-rejoin_probs(sc, _fsm(sc))[2])[:2].tolist() == [LEFT, DECELERATE]


def test_a_merging_member_at_a_crawl_speeds_up_to_the_flow_it_merges_into():
    # member 2 at 5 m/s in lane 2, an HDV 8 m behind it in the target lane at 20 m/s: no gap there is ever safe for
    # a crawling car, so failing the change it speeds up (TA seed 7261, development) ...
    def merging(obstacle):
        sc = scene([(100.0, 1, 20.0, 0), (88.0, 1, 20.0, 1), (70.0, 2, 5.0, 2), (62.0, 1, 20.0, -1)]
                   + ([(200.0, 2, 0.0, -1)] if obstacle else []))
        sc.arrays["kind"][4:] = KIND_STATIC
        return sc

    sc = merging(False)
    assert np.argsort(-rejoin_probs(sc, _fsm(sc))[2])[:2].tolist() == [LEFT, ACCELERATE]
    # ... but not toward an obstacle in its own lane (it drops back to merge before it)
    sc = merging(True)
    assert np.argsort(-rejoin_probs(sc, _fsm(sc))[2])[:2].tolist() == [LEFT, CRUISE]


def test_a_mate_opening_the_gap_for_a_member_stuck_behind_an_obstacle_does_not_follow_with_the_lqr():
    # member 1 in lane 1, a stalled car 60 m ahead of it there, merges into lane 2 beside member 2, which follows
    # the leader: member 2 drops back for it (DECELERATE) rather than follow the leader with its LQR (TA seed 7253,
    # development: the mate followed, the member queued behind the accident and halted there for good)
    def merging(obstacle):
        sc = scene([(110.0, 2, 10.0, 0), (90.0, 1, 10.0, 1), (88.0, 2, 10.0, 2)]
                   + ([(150.0, 1, 0.0, -1)] if obstacle else []))
        sc.arrays["kind"][3:] = KIND_STATIC
        return sc

    props = {i: AgentProposal(probs=(0.02, 0.02, 0.02, 0.04, 0.9), accel=0.5) for i in range(3)}
    for obstacle, follows in ((True, []), (False, [2])):
        sc = merging(obstacle)
        fsm = _fsm(sc)
        assert fsm.last_threat == "split" and rejoin_probs(sc, fsm).argmax(axis=1).tolist()[2] == DECELERATE
        d = Decider(3, fsm=fsm, shield=DEFAULT_SHIELD).decide(sc, props, 0, 0)
        assert [c.kind for c in d.commands][2] == ("meta" if obstacle else "accel")
        assert [e for e in d.events if e[0] == "lqr_follow"] == ([("lqr_follow", -1, {"cavs": follows})] if follows else [])
        if obstacle:
            assert d.commands[2].action == DECELERATE


def test_s2_followers_behind_a_mate_keep_formation_with_the_lqr():
    cfg = LQRConfig()
    sc = scene([(100.0, 1, 25.0, 0), (80.0, 1, 25.0, 1), (40.0, 1, 25.0, 2), (55.0, 1, 25.0, -1),
                (200.0, 1, 20.0, -1)])
    fsm = PlatoonFSM()
    props = {i: AgentProposal(probs=(0.02, 0.02, 0.02, 0.04, 0.9), accel=0.7 + i) for i in range(3)}
    d = Decider(3, fsm=fsm, shield=DEFAULT_SHIELD).decide(sc, props, 0, 0)
    assert d.mode == "S2" and fsm.last_threat == "intruder"
    # member 1 is directly behind the leader (a mate): its LQR acceleration; member 2 follows an HDV:
    # the projected meta-action; the leader: the projected meta-action
    assert [c.kind for c in d.commands] == ["meta", "accel", "meta"]
    assert d.commands[1].accel == 1.7 and ("lqr_follow", -1, {"cavs": [1]}) in d.events
    # far behind a mate the LQR closes at most closing_speed faster than the mate, never above v_max
    o = np.zeros((10, 6))
    o[0] = [1, 0, 0, 2 * (20.0 + V_RANGE) / (2 * V_RANGE) - 1, 0, 1]  # own speed 20 m/s
    o[1] = [1, 25.0 / X_RANGE, 0, 0, 0, 1.0]  # a mate 20 m ahead (bumper), same speed
    e = 20.0 - (cfg.d0 + cfg.h * 20.0)  # 14 m too wide: sqrt(2 * 1.0 * 14) = 5.3 m/s
    assert FormationController(1, cfg).accel(o) == pytest.approx(cfg.leader_gain * closing_speed(e, cfg))
    assert closing_speed(e, cfg) == pytest.approx(np.sqrt(2 * cfg.close_decel * 14.0)) and cfg.close_decel == 1.0
    o[0, 3] = 2 * (27.0 + V_RANGE) / (2 * V_RANGE) - 1  # at 27 m/s: v_max 30 caps it
    assert FormationController(1, cfg).accel(o) == pytest.approx(cfg.leader_gain * (cfg.v_max - 27.0))


def test_closing_speed_is_fast_from_a_wide_gap_and_close_max_near_it():
    cfg = LQRConfig()
    assert closing_speed(-5.0, cfg) == closing_speed(2.0, cfg) == cfg.close_max  # near: as before
    assert closing_speed(18.0, cfg) == pytest.approx(6.0)  # sqrt(2 * 1.0 * 18)
    assert closing_speed(500.0, cfg) == cfg.close_max_far
    assert closing_speed(500.0, LQRConfig(close_decel=0.0)) == cfg.close_max


def test_a_crashed_car_askew_across_lanes_is_in_the_platoons_lane():
    """TA seed 7 of the evaluation: an HDV crashed while changing lanes stands at y = 3.3 m (lane 1 by its
    centre), its body reaching into lane 0; the tail of a platoon in S1 in lane 0 ran into it."""
    platoon = [(300.0, 0, 24.0, 0), (287.0, 0, 24.0, 1), (250.0, 0, 24.0, 2)]
    between = scene(platoon, askew=(270.0, 3.3, 0.8))
    assert PlatoonFSM().threat(between) == "intruder"
    assert PlatoonFSM().threat(scene(platoon, askew=(270.0, 4.0, 0.0))) == ""  # straight in its own lane: routine
    ahead = scene(platoon[:2], askew=(400.0, 3.3, 0.8))
    assert PlatoonFSM().threat(ahead) == "ahead"  # a standing body 100 m ahead blocks the platoon's lane
    # the shield sees it too: the tail's margin over one tick is below zero 40 m before it (it needs ~43 m
    # to stop from 24 m/s), while the same car standing straight in its own lane leaves lane 0 free
    for y, h, blocked in ((3.3, 0.8, True), (4.0, 0.0, False)):
        sc = scene([(300.0, 0, 24.0, 0)], askew=(345.0, y, h))
        margin, collided, _, _ = sc.predict(np.array([[CRUISE]]), 1, shield=DEFAULT_SHIELD)
        assert (margin[0, 0] < 0.0) == blocked and not collided.any()


def test_a_crashed_car_still_sliding_counts_in_the_lanes_it_slides_into():
    """TA seed 7 of the evaluation again (commit da9754f): an HDV crashed at 2.1 m/s, heading -0.64 rad, its centre
    at y = 4.48 m; by its pose its body stayed outside lane 0's path (by 0.07 m at the closest), but highway-env
    brakes a crashed car at -v and it slid another 1.25 m toward lane 0, to rest in it.  The leader, in S1 in
    lane 0, drove on and ran into it.  The FSM and the shield judge such a car along its way to rest."""
    platoon = [(300.0, 0, 20.0, 0), (287.0, 0, 20.0, 1), (274.0, 0, 20.0, 2)]
    for v, blocked in ((2.1, True), (0.0, False)):
        sc = scene(platoon, askew=(360.0, 4.48, -0.638))
        sc.arrays["speed"][-1] = v
        assert PlatoonFSM().threat(sc) == ("ahead" if blocked else "")
        lone = scene([(300.0, 0, 20.0, 0)], askew=(330.0, 4.48, -0.638))
        lone.arrays["speed"][-1] = v
        margin, collided, _, _ = lone.predict(np.array([[CRUISE]]), 1, shield=DEFAULT_SHIELD)
        assert (margin[0, 0] < 0.0) == blocked and not collided.any()


def test_a_mate_turned_across_the_lanes_at_walking_pace_is_ahead_of_the_one_behind():
    """10 CAVs, traffic_accident at hard density, seed 14 (development): two CAVs queued behind the accident
    stood turned 45 degrees mid lane change (centre in lane 2, body reaching into lane 1); the tail, in lane 1
    3.5 m behind, kept creeping toward its mate further ahead under the LQR, one safe tick at a time, into it."""
    for heading, y, blocked in ((0.785, 7.35, True), (0.0, 8.0, False)):
        sc = scene([(475.0, 1, 0.5, 0), (454.5, 2, 0.12, 1), (450.5, 1, 0.07, 2)])
        sc.arrays["y"][1], sc.arrays["heading"][1] = y, heading
        margin, collided, _, _ = sc.predict(np.array([[CRUISE] * 3]), 1, accels=np.array([[np.nan, np.nan, 3.0]]),
                                            shield=DEFAULT_SHIELD)
        assert (margin[0, 2] < 0.0) == blocked and not collided.any()


def test_in_s2_the_leader_does_not_speed_away_from_a_mate_far_behind():
    drl_faster = np.tile([0.05, 0.05, 0.7, 0.1, 0.1], (3, 1))  # the actor's favourite: ACCELERATE
    far = scene([(100.0, 1, 25.0, 0), (60.0, 1, 25.0, 1), (48.0, 1, 25.0, 2)])  # a 35 m gap behind the leader
    p = cohere_probs(far, drl_faster, _fsm(far))
    # the leader's ACCELERATE ranked below cruising and braking (and, its lane clear, the lane changes last)
    assert np.argsort(-p[0]).tolist()[:3] == [DECELERATE, CRUISE, ACCELERATE]
    assert p[1:].argmax(axis=1).tolist() == [ACCELERATE, ACCELERATE]
    near = scene([(100.0, 1, 25.0, 0), (88.0, 1, 25.0, 1), (76.0, 1, 25.0, 2)])  # 7 m: it may accelerate
    assert cohere_probs(near, drl_faster, _fsm(near)).argmax(axis=1).tolist() == [ACCELERATE] * 3


def test_a_member_passes_an_obstacle_in_a_free_lane_before_it_rejoins():
    """TA seed 611 (development): the leader rejoined lane 1 past a stalled car; the middle member stood behind
    that car in lane 1 and the tail stood beside it, half way into lane 1, for the rest of the episode."""
    def stalled(vehicles):
        sc = scene(vehicles + [(130.0, 1, 0.0, -1)])
        sc.arrays["kind"][-1] = KIND_STATIC
        return sc

    sc = stalled([(200.0, 1, 20.0, 0), (100.0, 1, 10.0, 1), (128.0, 0, 10.0, 2)])
    sc.arrays["target_lane"][2] = 1  # the tail is changing into lane 1, beside the stalled car
    fsm = _fsm(sc)
    assert fsm.last_threat == "split"
    # both make for lane 0, free up to the car: the middle changes into it, the tail turns back into it
    assert rejoin_probs(sc, fsm).argmax(axis=1).tolist()[1:] == [LEFT, LEFT]
    # in lane 0 behind the car the tail drives on (no change into the car's lane); past it, it rejoins lane 1
    for x_tail, action in ((110.0, CRUISE), (140.0, RIGHT)):
        sc = stalled([(200.0, 1, 20.0, 0), (170.0, 1, 10.0, 1), (x_tail, 0, 10.0, 2)])
        assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist()[2] == action
    # nowhere free up to the car (lanes 0 and 2 blocked there too): the middle stays behind
    sc = stalled([(200.0, 1, 20.0, 0), (100.0, 1, 10.0, 1), (90.0, 1, 10.0, 2), (125.0, 0, 0.0, -1),
                  (125.0, 2, 0.0, -1)])
    sc.arrays["kind"][-3:] = KIND_STATIC
    assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist()[1] == DECELERATE


def test_members_in_a_blocked_lane_each_make_for_the_nearest_free_lane():
    """An accident across the left two lanes 150 m ahead, an HDV queued behind it in lane 0: every member in
    lane 0 (leader and followers, whatever the actor favours) ranks the change toward lane 2, the nearest lane
    free of both, first and the one away last; one already changing lanes, and one whose lane is blocked only beyond the FSM's blocked range,
    keep the ranking they had (development seed 528: the whole platoon queued behind the accident and stood
    there, too slow to merge into the moving free lane, from step 200 to the time limit)."""
    def accident(vehicles):
        sc = scene(vehicles + [(150.0, 0, 0.0, -1), (152.0, 1, 0.0, -1), (138.0, 0, 0.0, -1)])
        sc.arrays["kind"][-3:-1] = KIND_STATIC
        return sc

    platoon = [(100.0, 0, 20.0, 0), (88.0, 0, 20.0, 1), (76.0, 0, 20.0, 2)]
    sc = accident(platoon)
    p = cohere_probs(sc, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(sc))
    assert p.argmax(axis=1).tolist() == [RIGHT] * 3
    assert np.argsort(-p, axis=1)[:, -1].tolist() == [LEFT] * 3
    # the accident in lane 0 alone: lane 1 is the nearest lane free of it and of the queue
    sc = scene(platoon + [(150.0, 0, 0.0, -1), (138.0, 0, 0.0, -1)])
    sc.arrays["kind"][-2] = KIND_STATIC
    assert cohere_probs(sc, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(sc)).argmax(axis=1).tolist() == [RIGHT] * 3
    # an HDV halted in a queue with no obstacle ahead (it will drive on): the actor's choice stands for the
    # leader, the followers keep the leader's lane
    queued = scene(platoon + [(138.0, 0, 0.0, -1)])
    assert cohere_probs(queued, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(queued)).argmax(axis=1).tolist() == \
        [LEFT, ACCELERATE, ACCELERATE]
    # the tail already changing into lane 1: its ranking is the cohesion's (toward the leader's lane first)
    sc = accident(platoon)
    sc.arrays["target_lane"][2] = 1
    assert cohere_probs(sc, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(sc)).argmax(axis=1).tolist()[2] == LEFT
    # the same accident 250 m ahead, beyond the blocked range: nothing blocks, the leader keeps its lane
    far = scene(platoon + [(350.0, 0, 0.0, -1), (352.0, 1, 0.0, -1)])
    assert cohere_probs(far, np.tile(DRL_CHANGE_LEFT, (3, 1)), _fsm(far)).argmax(axis=1).tolist() == [ACCELERATE] * 3


def test_in_reformation_the_leader_waits_for_a_member_far_behind_down_to_5_m_s():
    """A member 35 m behind the leader (beyond half the join gap), the tail merging behind it: the leader past an
    slows for it at 8 m/s, and cruises at 6 m/s (a step down would target 0 m/s) and below 5 m/s (with the limit
    at 10 m/s the leader past the accident drove on far ahead of members stuck behind it: docs/formation.md)."""
    def split(v):
        return scene([(200.0, 1, v, 0), (160.0, 1, v, 1), (150.0, 2, v, 2)])

    sc = split(8.0)
    fsm = _fsm(sc)
    assert fsm.last_threat == "split"
    assert rejoin_probs(sc, fsm).argmax(axis=1).tolist() == [DECELERATE, CRUISE, LEFT]
    for v in (6.0, 4.0):
        sc = split(v)
        assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist()[0] == CRUISE


def test_in_reformation_the_leader_drives_past_a_hazard_before_it_waits():
    """The same split with an obstacle in lane 0 ending 13 m behind the leader (TA seed 7123, development: the
    leader waited beside the accident, holding its lane where the members stuck behind it merge): at 8 m/s it
    accelerates, at 20 m/s it cruises; with the obstacle 33 m behind it, or behind the lagging member, it waits."""
    def split(v, x_obstacle):
        sc = scene([(200.0, 1, v, 0), (160.0, 1, v, 1), (150.0, 2, v, 2), (x_obstacle, 0, 0.0, -1)])
        sc.arrays["kind"][-1] = KIND_STATIC
        return sc

    for v, x_obstacle, leader in ((8.0, 185.0, ACCELERATE), (20.0, 185.0, CRUISE), (8.0, 165.0, DECELERATE),
                                  (8.0, 150.0, DECELERATE)):
        sc = split(v, x_obstacle)
        fsm = _fsm(sc)
        assert fsm.last_threat == "split"
        assert rejoin_probs(sc, fsm).argmax(axis=1).tolist()[0] == leader, (v, x_obstacle)


def test_a_merging_member_whose_lane_is_blocked_ranks_any_free_lane_next():
    """The tail in lane 1 behind a stalled car, the platoon ahead in lane 0 (TA seed 7123, development: the change
    left was unsafe tick after tick and the tail queued behind the car while lane 2 flowed): it ranks the change
    toward the platoon first and the one into lane 2 second; without the car, the change right is not ranked."""
    def merging(stalled):
        sc = scene([(200.0, 0, 15.0, 0), (188.0, 0, 15.0, 1), (100.0, 1, 15.0, 2)]
                   + ([(130.0, 1, 0.0, -1)] if stalled else []))
        sc.arrays["kind"][3:] = KIND_STATIC
        return sc

    sc = merging(True)
    fsm = _fsm(sc)
    assert fsm.last_threat == "split"
    assert np.argsort(-rejoin_probs(sc, fsm)[2])[:2].tolist() == [LEFT, RIGHT]
    sc = merging(False)
    assert np.argsort(-rejoin_probs(sc, _fsm(sc))[2])[:2].tolist() == [LEFT, CRUISE]


def test_in_reformation_a_halted_member_with_its_way_clear_starts_again():
    """Cruising keeps a halt's 0 m/s for good (FO seed 5000: all three members stood for 23 s on a clear road). A
    halted member with its lane clear ahead accelerates; one with a halted mate just ahead waits for it; the
    leader halted mid lane change accelerates too (it moves sideways only when it moves)."""
    def halted(v):
        return scene([(130.0, 1, v, 0), (100.0, 2, v, 1), (88.0, 2, v, 2)])

    sc = halted(0.0)
    assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist() == [RIGHT, ACCELERATE, CRUISE]
    sc = halted(8.0)  # at speed: they cruise
    assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist() == [RIGHT, CRUISE, CRUISE]
    sc = halted(0.0)
    sc["target_lane"][0] = 2  # the leader is changing lanes to the majority's
    assert rejoin_probs(sc, _fsm(sc)).argmax(axis=1).tolist() == [ACCELERATE, CRUISE, CRUISE]  # 1 waits for it


def test_a_leader_holds_back_its_acceleration_while_its_mate_lags_behind():
    """After a slowdown the leader would accelerate at 3 m/s^2 while a follower closes at k_v (c(e) + dv): the
    leader pulled away from its platoon (HI seed 7101: the middle member 30 m behind for 8 s of S1)."""
    cfg = LQRConfig()
    o = np.zeros((10, 6))
    o[0] = [1, 0, 0, 2 * (15.0 + V_RANGE) / (2 * V_RANGE) - 1, 0, 1]  # own speed 15 m/s, nothing ahead
    assert FormationController(0, cfg).accel(o) == cfg.accel_limit[1]  # k_v (25 - 15) = 5: at the limit
    o[1] = [1, -30.0 / X_RANGE, 0, 0, 0, 1.0]  # a mate 25 m behind (bumper): 20 m beyond its 5 m reference
    assert FormationController(0, cfg).accel(o) == cfg.lead_accel_spread
    o[1, 1] = -12.0 / X_RANGE  # 7 m behind: within the tolerance
    assert FormationController(0, cfg).accel(o) == cfg.accel_limit[1]
    o[1, 1], o[1, 5] = -30.0 / X_RANGE, 0.0  # an HDV behind: not waited for
    assert FormationController(0, cfg).accel(o) == cfg.accel_limit[1]
