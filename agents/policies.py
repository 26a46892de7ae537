"""Policies.  The per-CAV interface (``agents.interface.Policy``, the one user plug-ins implement) is what an
agent process runs: its local observation in, five action probabilities (paper order) out; the coordinator
ranks them.

* ``cruise``  - always cruise (a reference, and the conservative stand-in);
* ``rule``    - keep a safe gap to the vehicle ahead, otherwise cruise near 25 m/s;
* ``random``  - seeded random probabilities;
* ``tricod``  - the shared TRPO actor (``agents.checkpoints``).

``make_model_policy`` wraps any trained model (TriCoD or a centralized baseline) into
one object that acts for the whole platoon of an in-process environment.
"""

from __future__ import annotations

import struct

import numpy as np

from agents.checkpoints import ActorPolicy, resolve_checkpoint
from agents.interface import Policy
from agents.numpy_actor import NumpyActor
from world.actions import (
    ACCELERATE,
    CRUISE,
    CRUISE_PROBS,
    DECELERATE,
    N_ACTIONS,
    decode_joint,
)
from world.observation import V_RANGE, X_RANGE, Y_RANGE_DEFAULT, global_features
from world.typed_config import ConfigError


def one_hot(a: int, eps: float = 0.0) -> np.ndarray:
    return np.array(one_hot_list(a, eps))


def one_hot_list(a: int, eps: float = 0.0) -> list[float]:
    p = [eps] * N_ACTIONS
    p[a] = 1.0 - eps * (N_ACTIONS - 1)
    return p


class CruisePolicy(Policy):  # the plug-ins' interface (agents.interface), as every built-in
    name = "cruise"

    def probs(self, obs):
        return np.array(CRUISE_PROBS)

    def probs_rows(self, rows):
        return list(CRUISE_PROBS)


def time_gap_action(v: float, gap: float | None, closing: float, min_gap: float = 6.0, time_gap: float = 1.2,
                    cruise_speed: float = 25.0) -> int:
    """Rule-based gap keeping with meta-actions: decelerate when the gap to the vehicle ahead (``gap``,
    None if none) is below ``min_gap + time_gap v`` or it is closed in under 4 s, else speed up to the
    cruise speed."""
    if gap is not None and (gap < min_gap + time_gap * max(v, 0.0) or (closing > 0 and gap / max(closing, 1e-3) < 4.0)):
        return DECELERATE
    return ACCELERATE if v < cruise_speed - 2.5 else CRUISE


_F32 = struct.Struct("f")


def _f32(x: float) -> float:
    """``x`` rounded to the nearest float32 (ties to even), as a Python float.  An operation on float32 values done
    in double and rounded so is numpy's float32 result exactly (+ - * /: 53 >= 2 * 24 + 2 bits)."""
    return _F32.unpack(_F32.pack(x))[0]


_X32, _Y32, _V32, _2V32, _EPS32 = (_f32(c) for c in (X_RANGE, Y_RANGE_DEFAULT, V_RANGE, 2 * V_RANGE, 1e-3))


class RuleBasedPolicy(Policy):
    """Brake when the time gap to the vehicle ahead in the lane is short, speed up when free."""

    name = "rule"
    TIME_GAP = 1.2  # [s]
    MIN_GAP = 6.0  # [m]
    CRUISE_SPEED = 25.0  # [m/s]

    def probs(self, obs):
        if isinstance(obs, np.ndarray) and obs.dtype == np.float32:
            return one_hot(self._action_f32(obs.tolist()), 0.02)
        return self._probs_numpy(obs)

    def probs_rows(self, rows):
        return one_hot_list(self._action_f32(rows), 0.02)

    def _probs_numpy(self, obs):
        """The definition, in numpy (in the observation's dtype)."""
        ego_v = (obs[0, 3] + 1) / 2 * (2 * V_RANGE) - V_RANGE  # absolute vx [m/s]
        rel = obs[1:]
        present = rel[:, 0] > 0.5
        dx = rel[:, 1] * X_RANGE
        dy = rel[:, 2] * Y_RANGE_DEFAULT
        dvx = rel[:, 3] * V_RANGE
        same = present & (np.abs(dy) < 2.0) & (dx > 0)
        gap, closing = None, 0.0
        if same.any():
            j = np.flatnonzero(same)[np.argmin(dx[same])]
            gap, closing = dx[j] - 5.0, -dvx[j]
        return one_hot(time_gap_action(ego_v, gap, closing, self.MIN_GAP, self.TIME_GAP, self.CRUISE_SPEED), 0.02)

    def _action_f32(self, o):
        """``_probs_numpy``'s action of a float32 observation (rows of Python floats), its float32 arithmetic done
        operation by operation on Python floats (an agent's every tick: a few microseconds instead of a dozen numpy
        calls; the same action for every observation, ``tests/agents/test_agent_kernels.py``)."""
        v = _f32(_f32(_f32(_f32(o[0][3] + 1.0) / 2.0) * _2V32) - _V32)
        best, gap = None, None
        for r in o[1:]:
            if r[0] > 0.5:
                dx = _f32(r[1] * _X32)
                if dx > 0 and abs(_f32(r[2] * _Y32)) < 2.0 and (best is None or dx < gap):
                    best, gap = r, dx
        free = ACCELERATE if v < _f32(self.CRUISE_SPEED - 2.5) else CRUISE
        if best is None:
            return free
        gap = _f32(gap - 5.0)
        closing = -_f32(best[3] * _V32)
        # time_gap_action on numpy float32 scalars: a Python float meeting one is rounded to float32 first
        headroom = 0.0 if 0.0 > v else _f32(_f32(self.TIME_GAP) * v)
        short = gap < _f32(self.MIN_GAP + headroom)
        if not short and closing > 0:
            short = _f32(gap / (_EPS32 if _EPS32 > closing else closing)) < 4.0
        return DECELERATE if short else free


class RandomPolicy(Policy):
    name = "random"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def probs(self, obs):
        return self.rng.dirichlet(np.ones(N_ACTIONS))


class ModelPolicy:
    """A trained model acting for the whole platoon of an in-process ``PlatoonEnv``."""

    def __init__(self, algo: str, model):
        self.algo, self.model = algo, model
        self.repeat = int(getattr(model, "action_repeat", 1))  # a baseline trained with action_repeat
        self.state = None
        self.start = True
        self.held, self.left = None, 0

    def reset(self) -> None:
        self.state, self.start = None, True
        self.held, self.left = None, 0

    def act(self, env) -> np.ndarray:
        if self.left > 0:  # the decision still held (action_repeat)
            self.left -= 1
            return self.held
        self.held, self.left = self._decide(env), self.repeat - 1
        return self.held

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """A baseline trained with ``norm_obs``: its observation standardised by the training statistics
        (those of the live training env while it trains, else those saved in the checkpoint)."""
        venv = self.model.get_vec_normalize_env() if hasattr(self.model, "get_vec_normalize_env") else None
        if venv is not None and venv.norm_obs:
            return venv.normalize_obs(obs)
        norm = getattr(self.model, "obs_norm", None)
        if norm is None:
            return obs
        z = (obs - norm["mean"]) / np.sqrt(norm["var"] + norm["epsilon"])
        return np.clip(z, -norm["clip"], norm["clip"]).astype(np.float32)

    def _decide(self, env) -> np.ndarray:
        if self.algo == "tricod":
            from agents.ctde import (
                actor_probs_for_env,  # lazy: torch: only for a TriCoD model
            )

            probs = actor_probs_for_env(self.model, env)
            return probs.argmax(axis=1)
        kind = getattr(self.model, "baseline_obs", "kinematics")  # what it was trained on
        obs = self.normalize(global_features(env.observation(), kind, env.cfg.lanes).reshape(1, -1))
        if self.algo == "rppo":
            a, self.state = self.model.predict(obs, state=self.state, episode_start=np.array([self.start]),
                                               deterministic=True)
            self.start = False
        else:
            a, _ = self.model.predict(obs, deterministic=True)
        return np.array(decode_joint(int(np.asarray(a).reshape(-1)[0]), env.n_cavs))


def make_model_policy(algo: str, model) -> ModelPolicy:
    return ModelPolicy(algo, model)


def play_episodes(env, policy: ModelPolicy, seeds, traces: list | None = None) -> list[dict]:
    """Run ``policy`` in ``env`` once per seed; the episode metrics of each, with ``reward`` (``traces``: a list that
    gets each episode's trace)."""
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        policy.reset()
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, info = env.step(policy.act(env))
            total += r
            done = term or trunc
        m = dict(info["episode_metrics"])
        m["reward"] = total
        out.append(m)
        if traces is not None:
            traces.append(env.trace())
    return out


AGENT_POLICIES = {"cruise": CruisePolicy, "rule": RuleBasedPolicy, "random": RandomPolicy}


def make_agent_policy(name: str, seed: int = 0, checkpoint: str | None = None) -> Policy:
    if name == "random":
        return RandomPolicy(seed)
    if name in AGENT_POLICIES:
        return AGENT_POLICIES[name]()
    if name == "tricod":

        path = resolve_checkpoint(checkpoint)
        # the exported numpy actor where it matches the checkpoint (no torch in the process), else torch
        return NumpyActor.for_checkpoint(path) or ActorPolicy.load(path)

    raise ConfigError(f"unknown policy {name!r}; choose one of {sorted(AGENT_POLICIES) + ['tricod']}")
