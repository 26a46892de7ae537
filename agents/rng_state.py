"""A training's random state, saved beside each checkpoint (``rng.pt``) and restored when the training resumes.

Without it a resumed training restarts its random streams: the CTDE vector envs seed each episode from a counter
that starts at 0 again (the episodes of the run's beginning come back), a baseline's environment is seeded anew
at construction, and torch's sampling starts from the model's seed.  Saved: torch's, numpy's and Python's global
generators, and per environment either its episode counter (TriCoD's vector envs) or its ``np_random`` (a
baseline's, through SB3's ``get_attr``).  The episode under way when the checkpoint was written is not
resumed (a checkpoint holds no simulator state): the resumed run starts the next episode of the stream.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch

FILE = "rng.pt"


def _envs(venv) -> dict:
    if hasattr(venv, "episodes_started"):
        return {"episodes": venv.episodes_started()}
    return {"np_random": venv.get_attr("np_random")}


def save(model, out: Path) -> Path:
    path = Path(out) / FILE
    torch.save({"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
                "envs": _envs(model.get_env())}, path)
    return path


def restore(model, out: Path) -> bool:
    """Restore the state saved in ``out`` (False where there is none: a training that predates it)."""
    path = Path(out) / FILE
    if not path.exists():
        return False
    state = torch.load(path, weights_only=False)
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    venv, envs = model.get_env(), state["envs"]
    if "episodes" in envs:
        venv.resume_episodes(envs["episodes"])
    else:
        for i, gen in enumerate(envs["np_random"]):
            venv.set_attr("np_random", gen, indices=i)
    return True
