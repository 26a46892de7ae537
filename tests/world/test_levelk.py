"""Level-K drivers: the game (pure), the vehicles in the world, the scenario files."""

import numpy as np
import pytest

from world.actions import ACCELERATE, CRUISE, DECELERATE, LEFT, RIGHT
from world.env import PlatoonEnv
from world.levelk import Driver, GameParams, Traffic, decide
from world.scenario_config import load_scenario_file
from world.typed_config import ConfigError
from world.vehicles import LevelKHDV

AGGRESSIVE = Driver(a=4.0, b=5.5, s0=7.5, T=0.9, delta=4.0, desired_speed=30.0, target_speed=30.0)


def traffic(rows, n_lanes=3):
    """rows: (x, v, lane[, target lane]) per vehicle; 5 m long, none stalled."""
    x = np.array([r[0] for r in rows], float)
    v = np.array([r[1] for r in rows], float)
    lane = np.array([r[2] for r in rows], int)
    tl = np.array([r[3] if len(r) > 3 else r[2] for r in rows], int)
    return Traffic(x, v, lane, tl, np.full(len(rows), 5.0), np.zeros(len(rows), bool), n_lanes)


def test_level1_overtakes_a_slow_car_into_a_free_lane_and_not_into_a_car_alongside():
    slow_ahead = [(0.0, 25.0, 2), (25.0, 15.0, 2)]
    assert decide(traffic(slow_ahead), 0, 1, AGGRESSIVE) == LEFT
    beside = slow_ahead + [(1.0, 25.0, 1)]
    assert decide(traffic(beside), 0, 1, AGGRESSIVE) not in (LEFT, RIGHT)
    # never off the road: lane 0 has no LEFT, the last lane no RIGHT
    assert decide(traffic([(0.0, 25.0, 0), (25.0, 15.0, 0)]), 0, 1, AGGRESSIVE) == RIGHT


def test_level1_cuts_in_before_a_platoon_car_only_while_the_car_is_slow_enough():
    """The same gap in the platoon's lane: taken when the CAV behind it is slow, refused when it closes fast."""
    base = [(0.0, 24.0, 2), (22.0, 14.0, 2), (60.0, 24.0, 1)]
    slow_cav = decide(traffic(base + [(-12.0, 22.0, 1)]), 0, 1, AGGRESSIVE)
    fast_cav = decide(traffic(base + [(-12.0, 33.0, 1)]), 0, 1, AGGRESSIVE)
    assert slow_cav == LEFT
    assert fast_cav != LEFT


def test_level2_anticipates_a_level1_neighbour_taking_the_same_gap():
    """Two drivers stuck behind slow cars on either side of a free middle lane: a level-1 driver assumes the
    other keeps its lane and moves over; a level-2 driver predicts the other's level-1 move and stays."""
    rows = [(0.0, 25.0, 2), (22.0, 14.0, 2), (0.5, 25.0, 0), (22.5, 14.0, 0)]
    assert decide(traffic(rows), 2, 1, AGGRESSIVE) == RIGHT  # the neighbour, as a level-1 driver, goes
    assert decide(traffic(rows), 0, 1, AGGRESSIVE) == LEFT
    assert decide(traffic(rows), 0, 2, AGGRESSIVE) not in (LEFT, RIGHT)


def test_speed_choices_follow_progress_and_own_safety():
    free = traffic([(0.0, 20.0, 1)])
    slow = Driver(**{**AGGRESSIVE.__dict__, "target_speed": 20.0})
    assert decide(free, 0, 1, slow) == ACCELERATE  # free road, below its desired speed
    stopped_ahead = traffic([(0.0, 25.0, 1), (40.0, 0.0, 1), (40.0, 0.0, 0), (40.0, 0.0, 2)])
    assert decide(stopped_ahead, 0, 1, AGGRESSIVE) in (DECELERATE, CRUISE)  # no way round: no lane change
    with pytest.raises(ValueError, match="level 0"):
        decide(free, 0, 0, AGGRESSIVE)


def test_reaction_time_makes_a_cut_in_need_a_larger_gap():
    """A gap that is enough when followers brake at once is refused when they react after 0.5 s."""
    rows = [(0.0, 22.0, 2), (22.0, 12.0, 2), (-11.0, 25.0, 1)]
    instant = GameParams(reaction_s=0.0)
    assert decide(traffic(rows), 0, 1, AGGRESSIVE, instant) == LEFT
    assert decide(traffic(rows), 0, 1, AGGRESSIVE, GameParams()) != LEFT


def run_levelk(seed, platoon_action, steps=60, scenario="adversarial_levelk", variant="level1_near"):
    env = PlatoonEnv(scenario=scenario, variant=variant)
    env.reset(seed=seed)
    for _ in range(steps):
        _, _, term, trunc, _ = env.step([platoon_action] * env.n_cavs)
        if term or trunc:
            break
    drivers = [v for v in env.road.vehicles if isinstance(v, LevelKHDV) and v.level > 0]
    return env, {v.vid: list(v.choices) for v in drivers}


def test_level1_drivers_react_to_what_the_platoon_does():
    """The same recorded scene (seed), two platoon behaviours: level-1 drivers near the platoon choose
    differently, from the first decision after the platoon's behaviour has made a difference."""
    _, slow = run_levelk(3, DECELERATE)
    _, fast = run_levelk(3, ACCELERATE)
    assert slow.keys() == fast.keys() and slow
    assert all(slow[k][0] == fast[k][0] for k in slow)  # the first decision sees the same scene
    differ = [k for k in slow if slow[k] != fast[k]]
    assert differ, "no level-1 driver reacted to the platoon"


def test_levelk_world_is_deterministic_per_seed():
    env_a, a = run_levelk(5, CRUISE, steps=45, variant="mixed")
    env_b, b = run_levelk(5, CRUISE, steps=45, variant="mixed")
    _, c = run_levelk(6, CRUISE, steps=45, variant="mixed")
    assert a == b
    ta, tb = env_a.trace(), env_b.trace()
    assert np.array_equal(ta.x, tb.x) and np.array_equal(ta.y, tb.y)
    assert a != c
    assert any(ch[1] in (LEFT, RIGHT) for k in a for ch in a[k])  # the drivers do change lanes


def test_levels_are_assigned_near_the_platoon_by_the_configured_shares():
    env = PlatoonEnv(scenario="adversarial_levelk", variant="level2_near")
    counts = np.zeros(3)
    for seed in range(4):
        env.reset(seed=seed)
        lead, tail = env.cavs[0].position[0], env.cavs[-1].position[0]
        for v in env.road.vehicles:
            if isinstance(v, LevelKHDV):
                counts[v.level] += 1
                if v.level:
                    assert tail - 150.0 <= v.position[0] <= lead + 150.0
                    assert not v.enable_lane_change  # the game chooses lanes, not MOBIL
    assert counts[1] == 0 and counts[2] > 0 and counts[0] > 0


def test_the_control_scenario_is_the_same_scene_at_level_0():
    k, c = PlatoonEnv(scenario="adversarial_levelk"), PlatoonEnv(scenario="adversarial_level0")
    for seed in (0, 1):
        _, ik = k.reset(seed=seed)
        _, ic = c.reset(seed=seed)
        assert ik["variant"] == ic["variant"]
        assert np.array_equal([v.position for v in k.road.vehicles], [v.position for v in c.road.vehicles])
        assert any(getattr(v, "level", 0) for v in k.road.vehicles)
        assert not any(getattr(v, "level", 0) for v in c.road.vehicles)


def test_levelk_config_errors_name_the_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("base: {levelk: {level1: 0.8, level2: 0.5}}\n")
    with pytest.raises(ConfigError, match="level1 0.8 \\+ level2 0.5 exceed 1"):
        load_scenario_file(p)
    p.write_text("base: {levelk: {level3: 0.1}}\n")
    with pytest.raises(ConfigError, match="levelk.level3"):
        load_scenario_file(p)
    p.write_text("trained_on: nowhere\n")
    with pytest.raises(ConfigError, match="trained_on"):
        load_scenario_file(p)
    env = PlatoonEnv(scenario="adversarial_levelk")
    env.reset(seed=0)
    v = next(v for v in env.road.vehicles if isinstance(v, LevelKHDV))
    with pytest.raises(ValueError, match="level 3"):
        v.set_level(3, GameParams(), 8)
