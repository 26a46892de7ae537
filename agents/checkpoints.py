"""Checkpoints: shipped trained policies, loading with clear errors, the decentralized actor.

Shipped policies live in ``agents/trained/<algo>_<scenario>.zip`` (SB3 zip files).  An
agent process runs only the shared TriCoD actor on its own local observation; the
safety mask is the coordinator's projection, so the actor sees all five actions allowed.
"""

from __future__ import annotations

import zipfile
from importlib.resources import files
from pathlib import Path

import numpy as np

from agents.interface import Policy
from world.provenance import note as note_read
from world.actions import N_ACTIONS
from world.observation import LANE_FEATURES
from world.scenario_config import load_scenario_file
from world.typed_config import ConfigError

TRAINED_DIR = Path(str(files("agents") / "trained"))  # package data: the shipped policies
DEFAULT_SCENARIO = "traffic_accident"


def shipped(algo: str, scenario: str, seed: int = 0) -> Path:
    """The shipped policy of ``algo`` on ``scenario`` of training seed ``seed`` (seed 0: the plain file)."""
    return TRAINED_DIR / (f"{algo}_{scenario}.zip" if seed == 0 else f"{algo}_{scenario}_s{seed}.zip")


def trained_on(scenario: str) -> str | None:
    """The scenario whose shipped policies ``scenario`` evaluates (its file's ``trained_on``), if any."""
    try:
        return load_scenario_file(scenario).trained_on
    except ConfigError:
        return None


def _find_checkpoint(path, scenario, algo, seed) -> Path | None:
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"checkpoint {p}: no such file")
        return p
    if scenario and shipped(algo, scenario, seed).is_file():
        return shipped(algo, scenario, seed)
    for sc in ((trained_on(scenario) if scenario else None), DEFAULT_SCENARIO):  # the file read only if needed
        if sc is not None and shipped(algo, sc, seed).is_file():
            return shipped(algo, sc, seed)
    return None


def resolve_checkpoint(path: str | Path | None, scenario: str | None = None, algo: str = "tricod",
                       seed: int = 0) -> Path:
    """The checkpoint to load: ``path`` if given, else the shipped one of training seed ``seed`` for
    ``scenario``, else for the scenario it is ``trained_on`` (a stress test trains nothing of its own), else
    the default."""
    found = _find_checkpoint(path, scenario, algo, seed)
    if found is not None:
        note_read(found)
        return found
    what = f"{algo} policy" + (f" of training seed {seed}" if seed else "")
    raise ConfigError(f"no shipped {what} in {TRAINED_DIR} for scenario {scenario!r}; train one: bench train "
                      f"--algo {algo} --scenario {scenario or DEFAULT_SCENARIO} --seed {seed}, and copy its final.zip "
                      f"to {shipped(algo, scenario or DEFAULT_SCENARIO, seed).name}")


SB3_ENTRIES = ("data", "policy.pth")  # what every stable-baselines3 checkpoint zip holds


def check_checkpoint_file(path: str | Path) -> Path:
    """A quick check, before any process starts and without torch, that ``path`` is an SB3 checkpoint:
    a readable zip with SB3's entries (a corrupt or foreign file fails here, naming it)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"checkpoint {p}: no such file")
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError) as exc:
        raise ConfigError(f"checkpoint {p}: not a checkpoint (not a zip file; corrupted?): {exc}") from None
    missing = [e for e in SB3_ENTRIES if e not in names]
    if missing or bad is not None:
        raise ConfigError(f"checkpoint {p}: not a stable-baselines3 checkpoint "
                          f"({'missing ' + ', '.join(missing) if missing else 'corrupt entry ' + str(bad)})")
    return p


def load_model(path: str | Path, algo: str, env=None):
    """Load an SB3 checkpoint, turning every failure into a ConfigError naming the file."""
    from agents.train_config import (
        model_class,  # lazy: stable-baselines3 and torch: only when a checkpoint is loaded
    )

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"checkpoint {p}: no such file")
    if not zipfile.is_zipfile(p):
        raise ConfigError(f"checkpoint {p}: not a checkpoint (not a zip file; corrupted?)")
    try:
        model = model_class(algo).load(p, device="cpu")
    except Exception as exc:  # noqa: BLE001 - the message must name the file
        raise ConfigError(f"checkpoint {p}: cannot be loaded as {algo} ({type(exc).__name__}: {exc})") from None
    if env is not None:
        _check_compatible(p, algo, model, env)
    return model


def _check_compatible(p: Path, algo: str, model, env) -> None:
    shape = model.observation_space.shape
    if algo == "tricod":
        k = int(np.prod(env.observation_space.shape[1:]))
        want = k + k * env.n_cavs + N_ACTIONS
        if shape != (want,):
            raise ConfigError(f"checkpoint {p}: observation size {shape[0]} does not match this scenario "
                              f"({want} = {env.n_cavs} CAVs x {k} local features + mask); wrong N or rows?")
    else:
        kind = getattr(model, "baseline_obs", "kinematics")  # the observation it was trained on
        per_cav = LANE_FEATURES if kind == "lanes" else int(np.prod(env.observation_space.shape[1:]))
        want = (env.n_cavs * per_cav,)
        if shape != want:
            raise ConfigError(f"checkpoint {p}: observation size {shape} does not match {want} "
                              f"({env.n_cavs} CAVs, baseline_obs {kind}); wrong N or rows?")
        if getattr(model.action_space, "n", None) != N_ACTIONS ** env.n_cavs:
            raise ConfigError(f"checkpoint {p}: {model.action_space} actions, expected 5^{env.n_cavs}")


class ActorPolicy(Policy):
    """The shared TriCoD actor, run on one CAV's local observation."""

    name = "tricod"

    def __init__(self, model, path: Path):
        from agents.ctde import (
            MaskedCTDEPolicy,  # lazy: torch: only when a checkpoint is loaded
        )

        if not isinstance(model.policy, MaskedCTDEPolicy):
            raise ConfigError(f"checkpoint {path}: not a TriCoD policy ({type(model.policy).__name__})")
        self.policy = model.policy
        self.path = path
        self.local_dim, self.global_dim = self.policy.local_dim, self.policy.global_dim

    @classmethod
    def load(cls, path: str | Path | None, scenario: str | None = None) -> "ActorPolicy":
        p = resolve_checkpoint(path, scenario)
        return cls(load_model(p, "tricod"), p)

    def reset(self, seed=None) -> None:
        pass

    def vector(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        flat = np.asarray(obs, dtype=np.float32).reshape(-1)
        if flat.size != self.local_dim:
            raise ConfigError(f"checkpoint {self.path}: expects {self.local_dim} local features, "
                              f"the observation has {flat.size}")
        m = np.ones(N_ACTIONS, np.float32) if mask is None else np.asarray(mask, np.float32)
        return np.concatenate([flat, np.zeros(self.global_dim, np.float32), m])[None, :]

    def probs(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        return self.policy.action_probs(self.vector(obs, mask))[0].astype(float)
