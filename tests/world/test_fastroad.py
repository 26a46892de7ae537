"""Our fast world must evolve bit for bit like stock highway-env, and observe the same."""

import numpy as np
import pytest

from world.actions import CRUISE, DECELERATE, TO_HIGHWAY_INDEX
from world.env import PlatoonEnv
from world.stock import stock_env_like


@pytest.mark.parametrize("scenario,variant", [
    ("human_interference", "cut_in_then_brake"),
    ("traffic_accident", "block_left_two"),
    ("flow_oscillation", "waves_short"),
    ("hil_static_obstruction", "block_center_and_right"),
])
def test_identical_to_stock(scenario, variant):
    env = PlatoonEnv(scenario=scenario, variant=variant, density=25.0)
    obs, _ = env.reset(seed=3)
    stock = stock_env_like(env)
    rng = np.random.default_rng(0)
    steps = 0
    for t in range(150):
        a = rng.choice([CRUISE, DECELERATE, 2, 0, 1], p=[0.5, 0.3, 0.1, 0.05, 0.05], size=env.n_cavs)
        sobs = stock.observation_type.observe()
        for i in range(env.n_cavs):
            assert np.array_equal(obs[i, :, :5], sobs[i]), f"observation of CAV {i} differs at step {t}"
        obs, _, term, trunc, _ = env.step(a)
        stock.step(tuple(TO_HIGHWAY_INDEX[x] for x in a))
        for v, s in zip(env.road.vehicles, stock.road.vehicles):
            assert np.array_equal(v.position, s.position), f"vehicle {v.vid} differs at step {t}"
            assert v.speed == s.speed and v.heading == s.heading and v.crashed == s.crashed
            assert v.lane_index[2] == s.lane_index[2]
            assert v.target_lane_index[2] == s.target_lane_index[2]
            assert getattr(v, "target_speed", None) == getattr(s, "target_speed", None)
        steps += 1
    assert steps == 150
