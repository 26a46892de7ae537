"""Overtaking as a platoon (agents.tricod.overtake), on small hand-built scenes."""

import numpy as np

from agents.tricod.fsm import PlatoonFSM
from agents.tricod.overtake import pace_lane
from agents.tricod.reform import cohere_probs, rejoin_probs
from tests.agents.test_reform import scene
from world.actions import CRUISE, LEFT, RIGHT

CRUISING = np.array([0.05, 0.05, 0.1, 0.1, 0.7])  # the actor's proposal: keep the lane at its speed
PLATOON = [(100.0, 1, 15.0, 0), (88.0, 1, 15.0, 1), (76.0, 1, 15.0, 2)]
SLOW_CAR = (130.0, 1, 15.0, -1)  # 25 m ahead of the leader, at the platoon's speed: routine but for the pace


def _fsm(sc) -> PlatoonFSM:
    fsm = PlatoonFSM()
    fsm.update(sc)
    return fsm


def test_a_platoon_behind_a_slow_car_overtakes_in_the_free_lane_beside_it():
    sc = scene(PLATOON + [SLOW_CAR, (150.0, 2, 15.0, -1)])  # lane 0 free, lane 2 as slow as its own
    assert PlatoonFSM(overtake=False).threat(sc) == ""  # without overtaking: routine, it follows at 15 m/s
    fsm = _fsm(sc)
    assert fsm.last_threat == "pace" and pace_lane(sc, np.arange(3)) == 0
    p = cohere_probs(sc, np.tile(CRUISING, (3, 1)), fsm)
    assert p.argmax(axis=1).tolist() == [LEFT, CRUISE, CRUISE]  # the leader goes first ...
    assert np.argsort(-p[0])[-1] == RIGHT
    # ... and once it changes lanes, the reformation brings the others to the faster lane, not it back
    sc.arrays["target_lane"][0] = 0
    assert fsm.update(sc)[0] == "S2" and fsm.last_threat == "split"
    assert rejoin_probs(sc, fsm).argmax(axis=1).tolist()[1:] == [LEFT, LEFT]


def test_no_overtaking_without_room_for_the_whole_platoon_or_a_faster_lane():
    beside = scene(PLATOON + [SLOW_CAR, (80.0, 0, 15.0, -1), (150.0, 2, 15.0, -1)])  # a car beside the tail
    assert PlatoonFSM().threat(beside) == ""
    closing = scene(PLATOON + [SLOW_CAR, (50.0, 0, 25.0, -1), (150.0, 2, 15.0, -1)])  # 10 m/s faster, 20 m back
    assert PlatoonFSM().threat(closing) == ""
    far_back = scene(PLATOON + [SLOW_CAR, (20.0, 0, 15.0, -1), (150.0, 2, 15.0, -1)])  # not closing: room
    assert PlatoonFSM().threat(far_back) == "pace"
    barely = scene(PLATOON + [SLOW_CAR, (170.0, 0, 17.0, -1), (150.0, 2, 15.0, -1)])  # 2 m/s faster: not worth it
    assert PlatoonFSM().threat(barely) == ""


def test_a_blocked_lane_is_left_by_each_member_on_its_own_not_as_an_overtake():
    sc = scene(PLATOON + [(150.0, 1, 0.0, -1)])  # a standing car ahead: the obstacle rules, not the pace
    assert pace_lane(sc, np.arange(3)) is None
