"""Training configuration (``configs/train/*.yaml``): the paper's hyperparameter table."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import msgspec

from world.observation import BASELINE_OBS
from world.config_files import CONFIG_DIR
from world.scenario_config import RewardWeights
from world.typed_config import Config, Range, load, read_yaml

TRAIN_DIR = CONFIG_DIR / "train"
REWARD_DIR = CONFIG_DIR / "reward"
ALGOS = ("tricod", "dqn", "a2c", "ppo", "rppo")


class TrainConfig(Config):
    learning_rate: Range(float, 1e-7, 1.0) = 5e-4  # eta
    n_steps: Range(int, 8, 100000) = 256  # steps per environment per update
    total_steps: Range(int, 1, 10**9) = 100_000  # N_t
    beta1: Range(float, 0.0, 100.0) = 1.0  # value-loss weight
    beta2: Range(float, 0.0, 10.0) = 0.01  # entropy weight
    batch_size: Range(int, 1, 100000) = 128  # minibatch lambda
    gamma: Range(float, 0.0, 1.0) = 0.8
    gae_lambda: Range(float, 0.0, 1.0) = 0.95
    target_kl: Range(float, 1e-5, 1.0) = 0.01  # TRPO trust region delta
    net_arch: tuple[int, ...] = (128, 128)
    n_envs: Range(int, 1, 64) = 1  # platoon environments
    eval_every: Range(int, 100, 10**9) = 10_000  # [env steps]
    eval_episodes: Range(int, 1, 1000) = 3
    checkpoint_every: Range(int, 100, 10**9) = 10_000
    mask: bool = True  # tricod: twin-world safety mask on the action probabilities
    mask_horizon: Range(int, 1, 200) = 15  # T_n [steps]
    duration: Range(float, 1.0, 3600.0) = 20.0  # training episode length [s]
    reward: str = "crash_never_pays"  # configs/reward/<name>.yaml or a path: the training reward
    # the baselines' policy at the start (ppo, a2c, rppo): uniform over the joint actions, the conservative
    # proposal of every CAV (world.actions.CRUISE_PROBS), the braking one (BRAKING_PROBS), as the action
    # head's bias (agents.training.start_from), or the rule planner cloned (agents.imitation: ppo, a2c)
    init_policy: Literal["uniform", "conservative", "braking", "rule"] = "uniform"
    clone_episodes: Range(int, 1, 10_000) = 30  # init_policy rule: demonstrations
    clone_epochs: Range(int, 0, 10_000) = 30  # init_policy rule: passes over them
    # the baselines (dqn, a2c, ppo, rppo): rewards divided by the running std of the discounted return
    # (stable-baselines3's VecNormalize, observations untouched), so that a crash's penalty does not make
    # the value loss swamp the policy's gradient under the shared gradient-norm clip (docs/learning.md)
    norm_reward: bool = False
    # the baselines: observations standardised by their running mean and std (VecNormalize's norm_obs, clipped
    # at 10 std).  The global observation puts a follower's 8 m gap at 0.04 and 1 m/s of closing speed at 0.0125
    # (highway-env's ranges: 200 m, 80 m/s); the statistics travel in the checkpoint (the model's ``obs_norm``)
    norm_obs: bool = False
    # the baselines' global observation: the CAVs' local observations flattened (the paper's), or ``lanes``: for
    # each CAV the nearest body ahead and behind in its lane and the two beside (world.observation.lane_features)
    baseline_obs: Literal[BASELINE_OBS] = "kinematics"
    # the baselines: each decision held for this many world steps (1: the paper's 15 Hz decisions).  Stored in
    # the checkpoint (the model's ``action_repeat``), so that every evaluation plays the policy the same way
    action_repeat: Range(int, 1, 15) = 1


def load_train_config(path: str | Path | None = None, **overrides) -> TrainConfig:
    p = Path(path) if path else TRAIN_DIR / "default.yaml"
    data = read_yaml(p)
    data.update({k: v for k, v in overrides.items() if v is not None})
    return load(TrainConfig, data, source=p)


def reward_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    return p if p.suffix in (".yaml", ".yml") else REWARD_DIR / f"{name_or_path}.yaml"


def env_overrides(cfg: TrainConfig) -> dict:
    """Scenario overrides of a training environment: episode length and the training reward."""
    return {"duration": cfg.duration, "reward": msgspec.to_builtins(load_reward(cfg.reward))}


def make_env(scenario: str, density, cfg: TrainConfig, n_cavs: int | None = None):
    """The training environment of ``cfg`` (a ``world.env.PlatoonEnv``)."""
    from world.env import PlatoonEnv  # highway-env: only where an environment is built

    return PlatoonEnv(scenario=scenario, density=density, n_cavs=n_cavs, overrides=env_overrides(cfg))


def model_class(algo: str):
    """The stable-baselines3 class of ``algo`` (imported here only: torch is heavy)."""
    from sb3_contrib import TRPO, RecurrentPPO
    from stable_baselines3 import A2C, DQN, PPO

    return {"tricod": TRPO, "dqn": DQN, "a2c": A2C, "ppo": PPO, "rppo": RecurrentPPO}[algo]


def load_reward(name_or_path: str) -> RewardWeights:
    """Reward weights from ``configs/reward/<name>.yaml`` (paper | crash_never_pays) or a YAML path."""
    p = reward_path(name_or_path)
    return load(RewardWeights, read_yaml(p), source=p)
