"""Whole episodes of the shipped TriCoD policy: the shield against no shield, on seeds where the paper's
projection (2 m bumper gap over 1 s, no brake, circle contact) let the platoon crash."""

import pytest

from bench.runtime.inprocess import run_inprocess

# seeds of the 100-episode table of commit 076b85f where TriCoD collided (results/eval/eval.csv of then)
CRASHED_BEFORE = [("human_interference", 12), ("traffic_accident", 3), ("flow_oscillation", 2)]


@pytest.mark.parametrize("scenario,seed", CRASHED_BEFORE)
def test_the_shield_keeps_the_platoon_out_of_the_crashes_it_had(scenario, seed):
    r = run_inprocess(scenario, seed=seed, policy="tricod")
    ep = r["per_episode"][0]
    assert not ep["collision"] and ep["steps"] == 451, ep


def test_identity_projection_collides_where_the_shield_does_not():
    # seed 0: the first seed at which the unshielded pipeline collides at fault (seed 12 until the FSM's
    # entry dwell went from 15 steps to 8, which changes every episode's course)
    bare = run_inprocess("human_interference", seed=0, policy="tricod", projection="identity")
    assert bare["per_episode"][0]["collision"] and bare["per_episode"][0]["collision_at_fault"]
    shielded = run_inprocess("human_interference", seed=0, policy="tricod", projection="priority")
    assert not shielded["per_episode"][0]["collision"]


def test_no_hdv_reverses_into_a_standing_cav():
    # traffic_accident seed 33: the leader stood behind stalled cars when an HDV, rolling backwards
    # at -0.7 m/s as highway-env's IDM allows, turned into it; HDVs no longer reverse
    from world.metrics import ROLE_HDV

    r = run_inprocess("traffic_accident", seed=33, policy="tricod", keep_trace=True)
    tr = r["traces"][0]
    assert tr.vx[:, tr.role == ROLE_HDV].min() >= 0.0
    assert not r["per_episode"][0]["collision"]


def test_s1_commands_are_checked_over_the_configured_look_ahead():
    # the leader's LQR brakes at 2.5 m/s^2 back to its set speed, the followers hold: held for 15 steps the
    # mates' stopping margins go negative (vetoed); judged over one tick the command stands
    import numpy as np
    from msgspec.structs import replace

    from agents.tricod.decision import AgentProposal, Decider
    from world.env import PlatoonEnv
    from world.shield import DEFAULT_SHIELD
    from agents.tricod.twin import TwinScene

    class AlwaysS1:
        def reset(self):
            pass

        def update(self, scene, step):
            return "S1", False

        vetoes = 0

        def veto(self):
            self.vetoes += 1

    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", density=1.0)
    env.reset(seed=0)
    sc = TwinScene.from_env(env)
    keep = sc["cav_index"] >= 0
    sc = TwinScene({k: v[keep].copy() for k, v in sc.arrays.items()}, 3)
    sc.arrays["speed"][:] = 30.0
    props = {i: AgentProposal("accel", (), a) for i, a in enumerate((-2.5, 0.0, 0.0))}
    fsm = AlwaysS1()
    held = Decider(3, shield=replace(DEFAULT_SHIELD, s1_check_steps=15), fsm=fsm).decide(sc, props, 0, 0)
    assert held.mode == "S2" and any(e[0] == "s1_vetoed" for e in held.events)
    assert fsm.vetoes == 1  # the veto reaches the FSM: S1 is left, its entry dwell starts again
    tick = Decider(3, shield=DEFAULT_SHIELD, fsm=AlwaysS1()).decide(sc, props, 0, 0)
    assert tick.mode == "S1" and [c.kind for c in tick.commands] == ["accel"] * 3
    assert np.isclose(tick.commands[0].accel, -2.5)


@pytest.mark.parametrize("seed", [77, 1057])
def test_no_hdv_changes_lanes_into_a_member_passing_a_slow_queue(seed):
    # flow_oscillation: the platoon passes a queue at 8-15 m/s in the next lane at 23-30 m/s; an aggressive
    # HDV there changes lanes when a member is 1-2 m ahead of it.  highway-env counts the contact within the
    # next step's travel as a crash (seed 77, step 332: the bodies 0.4 m apart), which the twin did not; and
    # the member drove its LQR acceleration (S1 at 77, lqr_follow in S2 at 1057) judged over one tick, where
    # the projection's 15 steps saw the merge and took DECELERATE.
    ep = run_inprocess("flow_oscillation", seed=seed, policy="tricod")["per_episode"][0]
    assert not ep["collision"] and ep["steps"] == 451, ep


def test_no_collision_behind_an_hdv_braking_harder_than_its_idm():
    # the falsified counterexample of human_interference (trial 153 of the TriCoD study, seed 4100276): a cut-in at
    # 3.2 s 15 m ahead, then the HDV ahead braking at 5.85 m/s^2 (inside hdv_brake_max) for 5.6 s.  The twin predicted
    # that HDV by IDM (accelerating), the margin eroded tick by tick and the leader hit it at 7.4 s, at fault
    from world.search_space import nested

    params = {"density": 31.170809042113234, "disturbances.cut_in.ahead_m": 15.346214809918289,
              "disturbances.cut_in.at_s": 3.1848164411288566, "disturbances.cut_in.speed_delta": -3.3435880080479556,
              "disturbances.emergency_brake.ahead_m": 28.85338052991292,
              "disturbances.emergency_brake.at_s": 3.5384974836400187,
              "disturbances.emergency_brake.decel": 5.848649576250729,
              "disturbances.emergency_brake.duration_s": 5.60034324701391, "drivers.aggressive": 0.8438407202995655}
    ep = run_inprocess("human_interference", seed=4100276, policy="tricod", variant="cut_in_then_brake",
                       overrides=nested(params))["per_episode"][0]
    assert not ep["collision"] and ep["steps"] == 451, ep
