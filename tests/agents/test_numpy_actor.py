import subprocess
import sys

import numpy as np
import pytest

from agents.checkpoints import ActorPolicy, shipped
from agents.numpy_actor import NumpyActor, actor_file, export
from world.typed_config import ConfigError

CK = shipped("tricod", "human_interference")


def _observations(n=400, seed=0):
    """Real local observations of the world plus random ones in the observation box."""
    from world.env import PlatoonEnv

    env = PlatoonEnv(scenario="human_interference")
    out = []
    for s in range(3):
        obs, _ = env.reset(seed=s)
        for _ in range(40):
            out += list(obs)
            obs, *_ = env.step(np.zeros(env.n_cavs, dtype=int) + 1)
    rng = np.random.default_rng(seed)
    out += list(rng.uniform(-1, 1, size=(n, *out[0].shape)).astype(np.float32))
    return out


def test_numpy_actor_equals_torch():
    torch_actor, np_actor = ActorPolicy.load(CK), NumpyActor.for_checkpoint(CK)
    assert np_actor is not None  # the shipped actor file matches the shipped checkpoint
    rng = np.random.default_rng(1)
    worst = 0.0
    for obs in _observations():
        mask = rng.random(5) > 0.3 if rng.random() < 0.5 else None
        if mask is not None and not mask.any():
            mask[0] = True
        a, b = torch_actor.probs(obs, mask), np_actor.probs(obs, mask)
        assert np.argmax(a) == np.argmax(b)
        worst = max(worst, float(np.abs(a - b).max()))
    assert worst < 1e-6


def test_stale_or_broken_actor_file_is_not_used(tmp_path):
    ck = tmp_path / "tricod_x.zip"
    ck.write_bytes(CK.read_bytes())
    assert NumpyActor.for_checkpoint(ck) is None  # nothing exported yet
    export(ck, ActorPolicy.load(ck).policy)
    assert NumpyActor.for_checkpoint(ck) is not None
    ck.write_bytes(CK.read_bytes() + b"\0")  # the checkpoint changed after the export
    assert NumpyActor.for_checkpoint(ck) is None
    actor_file(ck).write_bytes(b"not npz")
    with pytest.raises(ConfigError, match="actor file"):
        NumpyActor.for_checkpoint(ck)


def test_agent_process_runs_the_shipped_policy_without_torch():
    code = ("import sys, numpy as np\n"
            "from bench.runtime.agent_node import AgentLogic\n"
            "a = AgentLogic(1, 'tricod')\n"
            "p = a.propose(0, 0, np.zeros((10, 6), np.float32))\n"
            "assert abs(sum(p.probs) - 1) < 1e-6\n"
            "print(type(a.policy).__name__, *(m in sys.modules for m in ('torch', 'control', 'numba')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["NumpyActor", "False", "False", "False"]  # none of the heavy imports
