"""TriCoD's learner: centralized training, decentralized execution with one shared TRPO actor.

Each CAV is one SB3 "environment" of a vector env (parameter sharing).  Its observation
vector is ``[local (K*6) | global (N*K*6) | mask (5)]``: the actor reads only the local
part and the mask, the critic only the global part (a centralized critic).  The mask,
the twin world's verdict on each of the CAV's five actions, travels inside the
observation, so the masked logits (-1e8) are identical in the rollout and in TRPO's
update (``forward``, ``evaluate_actions``, ``get_distribution`` all apply it).

All CAVs receive the team reward R_global.  Departures from the paper are listed in
``docs/learning.md``.
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from world.actions import N_ACTIONS
from world.env import PlatoonEnv
from world.shield import DEFAULT_SHIELD
from agents.tricod.projection import safety_mask
from agents.tricod.twin import TwinScene

MASKED_LOGIT = -1e8


class CTDEExtractor(nn.Module):
    def __init__(self, local_dim: int, global_dim: int, arch: tuple[int, ...]):
        super().__init__()
        self.local_dim, self.global_dim = local_dim, global_dim

        def mlp(inp):
            layers, d = [], inp
            for h in arch:
                layers += [nn.Linear(d, h), nn.Tanh()]
                d = h
            return nn.Sequential(*layers)

        self.pi = mlp(local_dim)
        self.vf = mlp(global_dim)
        self.latent_dim_pi = self.latent_dim_vf = arch[-1]

    def forward(self, features):
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features):
        return self.pi(features[:, : self.local_dim])

    def forward_critic(self, features):
        return self.vf(features[:, self.local_dim: self.local_dim + self.global_dim])


class MaskedCTDEPolicy(ActorCriticPolicy):
    def __init__(self, *args, local_dim: int = 60, global_dim: int = 180, arch: tuple[int, ...] = (128, 128), **kw):
        self.local_dim, self.global_dim, self.arch = local_dim, global_dim, tuple(arch)
        super().__init__(*args, **kw)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = CTDEExtractor(self.local_dim, self.global_dim, self.arch)

    def _get_constructor_parameters(self):
        d = super()._get_constructor_parameters()
        d.update(local_dim=self.local_dim, global_dim=self.global_dim, arch=self.arch)
        return d

    def _masked_dist(self, obs, latent_pi):
        logits = self.action_net(latent_pi)
        allowed = obs[:, -N_ACTIONS:] > 0.5
        logits = th.where(allowed, logits, th.full_like(logits, MASKED_LOGIT))
        return self.action_dist.proba_distribution(action_logits=logits)

    def forward(self, obs, deterministic: bool = False):
        features = self.extract_features(obs)
        latent_pi, latent_vf = self.mlp_extractor(features)
        values = self.value_net(latent_vf)
        dist = self._masked_dist(obs, latent_pi)
        actions = dist.get_actions(deterministic=deterministic)
        return actions, values, dist.log_prob(actions)

    def evaluate_actions(self, obs, actions):
        features = self.extract_features(obs)
        latent_pi, latent_vf = self.mlp_extractor(features)
        dist = self._masked_dist(obs, latent_pi)
        return self.value_net(latent_vf), dist.log_prob(actions), dist.entropy()

    def get_distribution(self, obs):
        features = self.extract_features(obs)
        return self._masked_dist(obs, self.mlp_extractor.forward_actor(features))

    def _predict(self, observation, deterministic: bool = False):
        return self.get_distribution(observation).get_actions(deterministic=deterministic)

    def action_probs(self, obs: np.ndarray) -> np.ndarray:
        """Masked action probabilities (B, 5) for observation vectors (B, D)."""
        with th.no_grad():
            t = th.as_tensor(np.asarray(obs, dtype=np.float32))
            return self.get_distribution(t).distribution.probs.numpy()


def agent_vectors(local: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-CAV observation vectors [local | global | mask]: (N, K*6 + N*K*6 + 5)."""
    n = local.shape[0]
    flat = local.reshape(n, -1)
    glob = np.tile(local.reshape(1, -1), (n, 1))
    return np.concatenate([flat, glob, mask.astype(np.float32)], axis=1).astype(np.float32)


def env_mask(env: PlatoonEnv, use_mask: bool, horizon: int) -> np.ndarray:
    if not use_mask:
        return np.ones((env.n_cavs, N_ACTIONS), dtype=bool)
    return safety_mask(TwinScene.from_env(env), steps=horizon, shield=DEFAULT_SHIELD)  # training: the shipped shield


class PlatoonAgentsVecEnv(VecEnv):
    """P platoon environments x N CAVs = P*N SB3 environments sharing one policy."""

    def __init__(self, envs: list[PlatoonEnv], seed: int = 0, use_mask: bool = True, horizon: int = 15):
        self.envs = envs
        self.n_cavs = envs[0].n_cavs
        k_obs = int(np.prod(envs[0].observation_space.shape[1:]))
        self.local_dim, self.global_dim = k_obs, k_obs * self.n_cavs
        dim = self.local_dim + self.global_dim + N_ACTIONS
        obs_space = spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        super().__init__(len(envs) * self.n_cavs, obs_space, spaces.Discrete(N_ACTIONS))
        self.use_mask, self.horizon = use_mask, horizon
        self._seed = seed
        self._episode = 0
        self._actions = None
        self._obs = np.zeros((self.num_envs, dim), dtype=np.float32)

    def _agent_obs(self, p: int) -> np.ndarray:
        env = self.envs[p]
        return agent_vectors(env.observation(), env_mask(env, self.use_mask, self.horizon))

    def _reset_env(self, p: int) -> None:
        self.envs[p].reset(seed=self._seed * 100_003 + self._episode)
        self._episode += 1

    def episodes_started(self) -> list[int]:
        """The episode counter each env's next seed comes from (``agents.rng_state``: a resumed training goes on)."""
        return [self._episode]

    def resume_episodes(self, counts: list[int]) -> None:
        self._episode = int(counts[0])

    def reset(self):
        n = self.n_cavs
        for p in range(len(self.envs)):
            self._reset_env(p)
            self._obs[p * n:(p + 1) * n] = self._agent_obs(p)
        return self._obs.copy()

    def step_async(self, actions):
        self._actions = np.asarray(actions).reshape(-1)

    def step_wait(self):
        n = self.n_cavs
        rews = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos = [{} for _ in range(self.num_envs)]
        for p, env in enumerate(self.envs):
            _, r, term, trunc, info = env.step(self._actions[p * n:(p + 1) * n])
            sl = slice(p * n, (p + 1) * n)
            rews[sl] = r
            if term or trunc:
                final = self._agent_obs(p)
                for k in range(n):
                    infos[p * n + k] = {"terminal_observation": final[k], "TimeLimit.truncated": trunc and not term,
                                        "episode_metrics": info.get("episode_metrics", {})}
                dones[sl] = True
                self._reset_env(p)
            self._obs[sl] = self._agent_obs(p)
        return self._obs.copy(), rews, dones, infos

    def close(self):
        for e in self.envs:
            e.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.envs[i // self.n_cavs], attr_name) for i in self._idx(indices)]

    def set_attr(self, attr_name, value, indices=None):
        for i in self._idx(indices):
            setattr(self.envs[i // self.n_cavs], attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self.envs[i // self.n_cavs], method_name)(*args, **kwargs) for i in self._idx(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._idx(indices)]

    def seed(self, seed=None):
        if seed is not None:
            self._seed = seed
        return [self._seed] * self.num_envs

    def _idx(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


def make_tricod_model(vec: PlatoonAgentsVecEnv, cfg, seed: int):
    from sb3_contrib import TRPO

    return TRPO(MaskedCTDEPolicy, vec, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps,
                batch_size=cfg.batch_size, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, target_kl=cfg.target_kl,
                policy_kwargs={"local_dim": vec.local_dim, "global_dim": vec.global_dim, "arch": tuple(cfg.net_arch)},
                seed=seed, verbose=0, device="cpu")


def actor_probs_for_env(model, env: PlatoonEnv, use_mask: bool = True, horizon: int = 15) -> np.ndarray:
    """The shared actor's (masked) probabilities for every CAV of an in-process env: (N, 5).

    One forward pass per CAV, as each agent process runs it (a batched matmul may round
    differently in the last bit)."""
    vecs = agent_vectors(env.observation(), env_mask(env, use_mask, horizon))
    return np.concatenate([model.policy.action_probs(vecs[i:i + 1]) for i in range(len(vecs))])
