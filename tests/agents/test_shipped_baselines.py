"""The shipped DRL baselines (``agents/trained/<algo>_<scenario>[_s<k>].zip``): the rule planner's clone
on the per-lane view, then PPO, A2C, DQN or RecurrentPPO (``configs/train/baseline_lanes_gentle.yaml``,
``docs/learning.md``).  PPO and A2C must learn to survive without the shield (the baselines issue's mark:
collision rate <= 0.5), which they do only when they are played on the observation, and with the
statistics, they were trained on.  (DQN and RecurrentPPO lose the clone's safety in training: not asserted.)"""
import numpy as np
import pytest

from agents.checkpoints import load_model, shipped
from bench.experiments.evaluate import SCENARIOS, run_episodes

SEEDS = [1000, 1001, 1002, 1003, 1004, 1005]  # the first fresh seeds of results/eval/training_ppo/eval.md


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("algo,seeds", [("ppo", (0, 1, 2)), ("a2c", (0,)), ("dqn", (0,)), ("rppo", (0,))])
def test_shipped_baseline_carries_what_it_was_trained_on(algo, seeds, scenario):
    for k in seeds:
        model = load_model(shipped(algo, scenario, k), algo)
        assert model.baseline_obs == "lanes"
        mean, var = model.obs_norm["mean"], model.obs_norm["var"]
        assert mean.shape == var.shape == model.observation_space.shape
        assert np.isfinite(mean).all() and (var >= 0).all() and (var > 0).mean() > 0.5  # statistics of real data


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("algo", ["ppo", "a2c"])
def test_shipped_baseline_survives_and_drives_without_the_shield(algo, scenario):
    eps = run_episodes(algo, scenario, SEEDS)
    assert np.mean([e["collision"] for e in eps]) <= 0.5, [e["collision"] for e in eps]
    assert np.mean([e["avg_speed"] for e in eps]) > 5.0  # it drives, it does not stand still to be safe
