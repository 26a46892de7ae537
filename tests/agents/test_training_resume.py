"""A resumed training goes on with its random streams (agents.rng_state)."""

import numpy as np
import pytest
import torch as th

from agents.ctde import make_tricod_model
from agents.ctde_vec import make_vec_env
from agents.train_config import load_train_config
from agents.training import train
from tests.agents.test_training import TINY
from world.env import PlatoonEnv

@pytest.mark.parametrize("algo", ["tricod", "ppo"])
def test_a_resumed_training_goes_on_with_its_random_streams(tmp_path, algo):
    """The checkpoint's rng.pt carries torch's, numpy's and Python's state and the envs' (TriCoD: the episode
    counter its seeds come from; a baseline: its np_random): a resumed run continues them, it does not start
    the episodes of its beginning again."""
    cfg = load_train_config(**TINY)
    out = train(algo, "human_interference", 0, 120, tmp_path / algo, cfg, progress=False)
    first = th.load(out / "rng.pt", weights_only=False)
    train(algo, "human_interference", 0, 240, out, cfg, progress=False)
    second = th.load(out / "rng.pt", weights_only=False)
    assert not th.equal(first["torch"], second["torch"])
    if algo == "tricod":
        assert second["envs"]["episodes"][0] > first["envs"]["episodes"][0] > 0  # counted on, not from 0
    else:
        (g1,), (g2,) = first["envs"]["np_random"], second["envs"]["np_random"]
        assert g1.bit_generator.state != g2.bit_generator.state


def test_restoring_the_random_state_puts_the_envs_where_they_were(tmp_path):
    from agents import rng_state

    cfg = load_train_config(**TINY)
    vec = make_vec_env("human_interference", None, 0, cfg)
    model = make_tricod_model(vec, cfg, 0)
    vec.reset()
    vec.reset()
    rng_state.save(model, tmp_path)
    saved_torch = th.get_rng_state()
    vec.resume_episodes([0])
    th.rand(3)
    assert rng_state.restore(model, tmp_path) and vec.episodes_started() == [2]
    assert th.equal(th.get_rng_state(), saved_torch)
    env = PlatoonEnv(scenario="human_interference")
    env.reset(seed=0 * 100_003 + 2)  # the episode a resumed run starts next: the third of seed 0
    vec.reset()
    assert np.array_equal(vec.envs[0].trace(last=True).x, env.trace(last=True).x)
    assert not rng_state.restore(model, tmp_path / "none")  # a training from before rng.pt: nothing to restore
