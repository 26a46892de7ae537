"""world.parallel_env: the PettingZoo ParallelEnv over the platoon world."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import world
from world.actions import CRUISE, DECELERATE
from world.env import PlatoonEnv


def test_parallel_api_test_passes():
    parallel_api_test(world.parallel_env(scenario="traffic_accident"), num_cycles=200)


def test_seeded_runs_are_identical():
    parallel_seed_test(lambda: world.parallel_env(scenario="human_interference"), num_cycles=60)

    def run(seed):
        env = world.parallel_env(scenario="human_interference")
        obs, _ = env.reset(seed=seed)
        for agent in env.possible_agents:
            env.action_space(agent).seed(seed)
        out = []
        while env.agents:
            acts = {a: env.action_space(a).sample() for a in env.agents}
            obs, rew, term, trunc, _ = env.step(acts)
            out.append((np.stack([obs[a] for a in env.possible_agents]), tuple(rew.values())))
            if len(out) == 40:
                break
        return out

    a, b, c = run(3), run(3), run(4)
    assert all(np.array_equal(x[0], y[0]) and x[1] == y[1] for x, y in zip(a, b)) and len(a) == len(b)
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c))


def test_agents_rewards_and_termination_follow_the_world():
    env = world.parallel_env(scenario="traffic_accident", variant="stalled_in_lane")
    obs, infos = env.reset(seed=0)
    assert env.agents == ["cav_0", "cav_1", "cav_2"]
    assert obs["cav_1"].shape == env.observation_space("cav_1").shape and obs["cav_1"].dtype == np.float32
    assert np.array_equal(env.state(), np.concatenate([obs[a].reshape(-1) for a in env.agents]))
    assert env.state().shape == env.state_space.shape
    _, rew, term, trunc, info = env.step({a: CRUISE for a in env.agents})
    ref = PlatoonEnv(scenario="traffic_accident", variant="stalled_in_lane")
    ref.reset(seed=0)
    assert tuple(rew.values()) == ref.step([CRUISE] * 3)[4]["agents_rewards"]  # each agent's own paper reward
    assert not any(term.values()) and not any(trunc.values())
    # cruising into the stalled car: the first crash ends the episode for every agent
    steps = 1
    while env.agents:
        _, rew, term, trunc, info = env.step({a: CRUISE for a in env.agents})
        steps += 1
    assert all(term.values()) and not any(trunc.values())
    assert any(i["crashed"] for i in info.values())
    assert info["cav_0"]["episode_metrics"]["collision"] is True
    assert steps < env.world.cfg.max_steps


def test_truncation_at_the_duration_and_clear_errors():
    env = world.parallel_env(scenario="human_interference", overrides={"duration": 1.0})
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"missing agents \['cav_2'\]"):
        env.step({"cav_0": CRUISE, "cav_1": CRUISE})
    with pytest.raises(ValueError, match="unknown or finished agents \\['cav_9'\\]"):
        env.step({"cav_0": CRUISE, "cav_1": CRUISE, "cav_2": CRUISE, "cav_9": CRUISE})
    with pytest.raises(ValueError, match=r"actions\['cav_1'\]: 7 is not a meta-action"):
        env.step({"cav_0": CRUISE, "cav_1": 7, "cav_2": CRUISE})
    with pytest.raises(ValueError, match="unknown agent 'cav_5'"):
        env.observation_space("cav_5")
    term = trunc = {}
    for _ in range(15):
        _, _, term, trunc, _ = env.step({a: DECELERATE for a in env.agents})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})
