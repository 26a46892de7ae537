import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import world
from world.actions import CRUISE, DECELERATE
from world.env import PlatoonEnv


def run(env, seed, actions=None, steps=60):
    obs, info = env.reset(seed=seed)
    out = [obs.copy()]
    for t in range(steps):
        a = actions[t] if actions is not None else np.full(env.n_cavs, CRUISE)
        obs, r, term, trunc, info = env.step(a)
        out.append(obs.copy())
        if term or trunc:
            break
    return np.array(out), env.trace()


def test_registered_and_make_with_kwargs():
    env = gym.make(world.ENV_ID, scenario="traffic_accident", density="hard")
    assert env.unwrapped.cfg.density == 30.0
    env.close()


def test_check_env_passes():
    env = PlatoonEnv(scenario="human_interference")
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("scenario", ["human_interference", "flow_oscillation", "traffic_accident"])
def test_same_seed_same_episode(scenario):
    rng = np.random.default_rng(1)
    acts = rng.integers(0, 5, size=(60, 3))
    o1, t1 = run(PlatoonEnv(scenario=scenario), 7, acts)
    o2, t2 = run(PlatoonEnv(scenario=scenario), 7, acts)
    assert np.array_equal(o1, o2)
    assert np.array_equal(t1.x, t2.x) and np.array_equal(t1.y, t2.y) and np.array_equal(t1.vx, t2.vx)
    o3, t3 = run(PlatoonEnv(scenario=scenario), 8, acts)
    assert t3.x.shape != t1.x.shape or not np.array_equal(t1.x, t3.x)


def test_per_agent_info_and_spaces():
    env = PlatoonEnv(scenario="human_interference", n_cavs=4)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, env.cfg.obs_vehicles, 6)
    assert env.action_space.nvec.tolist() == [5, 5, 5, 5]
    obs, r, term, trunc, info = env.step([CRUISE] * 4)
    assert len(info["agents_rewards"]) == 4 and len(info["agents_crashed"]) == 4
    assert len(info["agents_terminated"]) == 4
    assert env.global_observation().shape == (4 * env.cfg.obs_vehicles * 6,)
    # the ego row carries delta_platoon = 1, other CAVs are marked too
    assert (obs[:, 0, 5] == 1).all()
    assert obs[0, 1:, 5].sum() >= 1  # the follower is seen by the leader


def test_termination_for_any_cav_crash():
    env = PlatoonEnv(scenario="hil_static_obstruction", variant="block_center_and_left")
    env.reset(seed=0)
    term = False
    for _ in range(400):
        _, _, term, trunc, info = env.step([CRUISE] * 3)
        if term or trunc:
            break
    assert term, "cruising into a two-lane blockage must end in a crash"
    assert any(info["agents_crashed"])
    assert info["episode_metrics"]["collision"] is True
    assert info["episode_metrics"]["passed"] is False


def test_render_rgb_headless():
    env = PlatoonEnv(scenario="human_interference", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 1.0  # not a blank frame
    env.close()


def test_platoon_formation_and_cav_count_limit():
    env = PlatoonEnv(scenario="human_interference", n_cavs=10, overrides={"platoon_gap": 6.0})
    env.reset(seed=0)
    xs = [c.position[0] for c in env.cavs]
    lanes = {c.lane_index[2] for c in env.cavs}
    assert len(lanes) == 1
    assert np.allclose(-np.diff(xs), 6.0 + 5.0)


def test_decelerate_slows_the_platoon():
    env = PlatoonEnv(scenario="human_interference", variant="aggressive_crowd", overrides={"density": 5.0})
    env.reset(seed=0)
    v0 = [c.speed for c in env.cavs]
    for _ in range(15):
        env.step([DECELERATE] * 3)
    assert all(c.speed < v - 3 for c, v in zip(env.cavs, v0))
