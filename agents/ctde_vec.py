"""The CTDE vector env with each platoon environment in its own worker process.

Same observations, rewards and episode handling as ``PlatoonAgentsVecEnv`` (the workers
build the per-CAV vectors, twin-world mask included), but P platoons step in parallel on
P cores.  Workers are started with the ``spawn`` method (nothing is forked).
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from agents.ctde import PlatoonAgentsVecEnv, agent_vectors, env_mask
from agents.train_config import env_overrides, make_env
from world.actions import N_ACTIONS


def _worker(conn, scenario, density, n_cavs, overrides, seed_base, use_mask, horizon):
    import torch

    torch.set_num_threads(1)
    from world.env import (
        PlatoonEnv,  # lazy: highway-env, in the worker, after torch is limited to one thread
    )

    env = PlatoonEnv(scenario=scenario, density=density, n_cavs=n_cavs, overrides=overrides)
    episode = 0

    def vectors():
        return agent_vectors(env.observation(), env_mask(env, use_mask, horizon))

    def reset():
        nonlocal episode
        env.reset(seed=seed_base + episode)
        episode += 1

    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "spec":
                conn.send((env.n_cavs, int(np.prod(env.observation_space.shape[1:]))))
            elif cmd == "reset":
                reset()
                conn.send(vectors())
            elif cmd == "step":
                _, r, term, trunc, info = env.step(arg)
                final, metrics = None, None
                if term or trunc:
                    final, metrics = vectors(), info.get("episode_metrics", {})
                    reset()
                conn.send((vectors(), float(r), bool(term), bool(trunc), final, metrics))
            elif cmd == "episodes":  # the counter the next episode's seed comes from (agents.rng_state)
                conn.send(episode)
            elif cmd == "set_episodes":
                episode = int(arg)
                conn.send(episode)
            elif cmd in ("get_attr", "set_attr", "env_method"):
                try:
                    if cmd == "get_attr":
                        out = getattr(env, arg)
                    elif cmd == "set_attr":
                        out = setattr(env, *arg)
                    else:
                        out = getattr(env, arg[0])(*arg[1], **arg[2])
                    conn.send(("ok", out))
                except Exception as exc:  # noqa: BLE001 - raised again in the parent, naming the worker
                    conn.send(("error", f"{type(exc).__name__}: {exc}"))
            elif cmd == "close":
                break
    finally:
        conn.close()


class SubprocPlatoonVecEnv(VecEnv):
    def __init__(self, scenario, density, n_cavs, overrides: dict, n_envs: int, seed: int = 0,
                 use_mask: bool = True, horizon: int = 15):
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        for p in range(n_envs):
            a, b = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(b, scenario, density, n_cavs, overrides,
                                                     seed * 100_003 + p * 1_000_000, use_mask, horizon), daemon=True)
            proc.start()
            b.close()
            self.conns.append(a)
            self.procs.append(proc)
        self.conns[0].send(("spec", None))
        self.n_cavs, k_obs = self.conns[0].recv()
        self.local_dim, self.global_dim = k_obs, k_obs * self.n_cavs
        dim = self.local_dim + self.global_dim + N_ACTIONS
        super().__init__(n_envs * self.n_cavs, spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32),
                         spaces.Discrete(N_ACTIONS))
        self._actions = None

    def reset(self):
        for c in self.conns:
            c.send(("reset", None))
        return np.concatenate([c.recv() for c in self.conns]).astype(np.float32)

    def step_async(self, actions):
        a = np.asarray(actions).reshape(-1)
        n = self.n_cavs
        for p, c in enumerate(self.conns):
            c.send(("step", a[p * n:(p + 1) * n]))

    def step_wait(self):
        n = self.n_cavs
        obs = np.zeros((self.num_envs, self.observation_space.shape[0]), np.float32)
        rews = np.zeros(self.num_envs, np.float32)
        dones = np.zeros(self.num_envs, bool)
        infos = [{} for _ in range(self.num_envs)]
        for p, c in enumerate(self.conns):
            vec, r, term, trunc, final, metrics = c.recv()
            sl = slice(p * n, (p + 1) * n)
            obs[sl], rews[sl] = vec, r
            if final is not None:
                dones[sl] = True
                for k in range(n):
                    infos[p * n + k] = {"terminal_observation": final[k], "TimeLimit.truncated": trunc and not term,
                                        "episode_metrics": metrics}
        return obs, rews, dones, infos

    def close(self):
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(5)

    def _ask(self, cmd: str, arg, indices) -> list:
        """``cmd`` on the platoon env behind each index (one per CAV: a platoon's CAVs share it)."""
        out = []
        for i in self._idx(indices):
            c = self.conns[i // self.n_cavs]
            c.send((cmd, arg))
            status, value = c.recv()
            if status != "ok":
                raise RuntimeError(f"platoon worker {i // self.n_cavs}: {cmd} {arg!r}: {value}")
            out.append(value)
        return out

    def get_attr(self, attr_name, indices=None):
        return self._ask("get_attr", attr_name, indices)

    def set_attr(self, attr_name, value, indices=None):
        self._ask("set_attr", (attr_name, value), indices)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return self._ask("env_method", (method_name, args, kwargs), indices)

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._idx(indices)]

    def seed(self, seed=None):
        return [seed] * self.num_envs

    def episodes_started(self) -> list[int]:
        """Each worker's episode counter (``agents.rng_state``: a resumed training goes on)."""
        for c in self.conns:
            c.send(("episodes", None))
        return [int(c.recv()) for c in self.conns]

    def resume_episodes(self, counts: list[int]) -> None:
        for c, n in zip(self.conns, counts):
            c.send(("set_episodes", n))
        for c in self.conns:
            c.recv()

    def _idx(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


def make_vec_env(scenario, density, seed, cfg, n_cavs=None):
    """In-process with one platoon env; with ``n_envs > 1`` each platoon env in its own worker process."""
    if cfg.n_envs > 1:
        return SubprocPlatoonVecEnv(scenario, density, n_cavs, env_overrides(cfg), cfg.n_envs, seed=seed,
                                    use_mask=cfg.mask, horizon=cfg.mask_horizon)
    envs = [make_env(scenario, density, cfg, n_cavs)]
    return PlatoonAgentsVecEnv(envs, seed=seed, use_mask=cfg.mask, horizon=cfg.mask_horizon)
