"""Whole episodes of the shipped TriCoD policy: the shield against no shield, on seeds where the paper's
projection (2 m bumper gap over 1 s, no brake, circle contact) let the platoon crash."""

import pytest

from bench.inprocess import run_inprocess

# seeds of the 100-episode table of commit 076b85f where TriCoD collided (docs/eval/eval.csv of then)
CRASHED_BEFORE = [("human_interference", 12), ("traffic_accident", 3), ("flow_oscillation", 2)]


@pytest.mark.parametrize("scenario,seed", CRASHED_BEFORE)
def test_the_shield_keeps_the_platoon_out_of_the_crashes_it_had(scenario, seed):
    r = run_inprocess(scenario, seed=seed, policy="tricod")
    ep = r["per_episode"][0]
    assert not ep["collision"] and ep["steps"] == 451, ep


def test_identity_projection_collides_where_the_shield_does_not():
    bare = run_inprocess("human_interference", seed=12, policy="tricod", projection="identity")
    assert bare["per_episode"][0]["collision"] and bare["per_episode"][0]["collision_at_fault"]
    shielded = run_inprocess("human_interference", seed=12, policy="tricod", projection="priority")
    assert not shielded["per_episode"][0]["collision"]


def test_no_hdv_reverses_into_a_standing_cav():
    # traffic_accident seed 33: the leader stood behind stalled cars when an HDV, rolling backwards
    # at -0.7 m/s as highway-env's IDM allows, turned into it; HDVs no longer reverse
    from world.metrics import ROLE_HDV

    r = run_inprocess("traffic_accident", seed=33, policy="tricod", keep_trace=True)
    tr = r["traces"][0]
    assert tr.vx[:, tr.role == ROLE_HDV].min() >= 0.0
    assert not r["per_episode"][0]["collision"]
