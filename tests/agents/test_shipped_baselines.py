"""The shipped PPO baselines (``agents/trained/ppo_<scenario>[_s<k>].zip``): the rule planner's clone on the
per-lane view, then PPO (``configs/train/baseline_lanes_gentle.yaml``, ``docs/learning.md``).  They must learn
to survive without the shield (the baselines issue's mark: collision rate <= 0.5), which they do only when
they are played on the observation, and with the statistics, they were trained on."""
import numpy as np
import pytest

from agents.checkpoints import load_model, shipped
from bench.experiments.evaluate import SCENARIOS, run_episodes

SEEDS = [1000, 1001, 1002, 1003, 1004, 1005]  # the first fresh seeds of docs/eval/training_seeds.md


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_shipped_ppo_carries_what_it_was_trained_on(scenario):
    for k in (0, 1, 2):
        model = load_model(shipped("ppo", scenario, k), "ppo")
        assert model.baseline_obs == "lanes"
        mean, var = model.obs_norm["mean"], model.obs_norm["var"]
        assert mean.shape == var.shape == model.observation_space.shape
        assert np.isfinite(mean).all() and (var >= 0).all() and (var > 0).mean() > 0.5  # statistics of real data


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_shipped_ppo_survives_and_drives_without_the_shield(scenario):
    eps = run_episodes("ppo", scenario, SEEDS)
    assert np.mean([e["collision"] for e in eps]) <= 0.5, [e["collision"] for e in eps]
    assert np.mean([e["avg_speed"] for e in eps]) > 5.0  # it drives, it does not stand still to be safe
