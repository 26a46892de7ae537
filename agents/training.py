"""``bench train``: TriCoD (CTDE TRPO, masked) and the DRL baselines DQN, A2C, PPO, RecurrentPPO.

Baselines control the platoon centrally, as the authors' reference code does: one policy
on the global observation choosing one of the 5^N joint actions.  TriCoD trains one
actor shared by all CAVs on each CAV's local observation, with a centralized critic
(``agents.ctde``).

Outputs in ``--out`` (default ``runs/train/<algo>_<scenario>_s<seed>``): ``progress.csv``
(one row per finished episode), ``eval.csv`` (periodic deterministic evaluation),
``checkpoint.zip`` (latest, resumable) and ``final.zip``.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback

from agents import rng_state
from agents.ctde import make_tricod_model
from agents.ctde_vec import make_vec_env
from agents.imitation import clone_into, demonstrations
from agents.numpy_actor import export
from agents.policies import make_model_policy, play_episodes
from agents.train_config import ALGOS, TrainConfig, make_env, model_class, reward_path
from world.actions import CRUISE_PROBS, all_joint_actions, decode_joint, joint_size
from world.env import PlatoonEnv
from world.observation import BASELINE_OBS, LANE_FEATURES, global_features
from world.typed_config import ConfigError
from world.vehicles import PlatoonVehicle


class JointActionEnv(gym.Wrapper):
    """Centralized control: global observation in (the CAVs' local observations flattened, or with
    ``features="lanes"`` their per-lane view, ``world.observation.lane_features``), one joint action (quinary
    code) out, held for ``repeat`` world steps (their rewards summed; the episode's end cuts it short)."""

    def __init__(self, env: PlatoonEnv, repeat: int = 1, features: str = "kinematics"):
        super().__init__(env)
        if repeat < 1:
            raise ConfigError(f"action_repeat {repeat}: must be >= 1")
        if features not in BASELINE_OBS:
            raise ConfigError(f"baseline_obs {features!r}: choose one of {BASELINE_OBS}")
        self.repeat, self.features = repeat, features
        n = env.n_cavs
        shape = (int(np.prod(env.observation_space.shape)) if features == "kinematics" else n * LANE_FEATURES,)
        bound = 1.0 if features == "kinematics" else 10.0
        self.observation_space = spaces.Box(-bound, bound, shape=shape, dtype=np.float32)
        self.action_space = spaces.Discrete(joint_size(n))

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        return self.flat(obs), info

    def flat(self, obs: np.ndarray) -> np.ndarray:
        return global_features(obs, self.features, self.env.unwrapped.cfg.lanes)

    def step(self, action):
        acts = decode_joint(int(action), self.env.unwrapped.n_cavs)
        total = 0.0
        for _ in range(self.repeat):
            obs, r, term, trunc, info = self.env.step(acts)
            total += r
            if term or trunc:
                break
        return self.flat(obs), total, term, trunc, info


def check_reward(cfg: TrainConfig, env: PlatoonEnv, log=print) -> float:
    """Refuse a training reward under which a crash can pay (the paper's own weights excepted,
    kept for comparison: they are trained with a warning).  Returns the crash margin."""
    w = env.cfg.reward
    gamma = cfg.gamma ** (1.0 / cfg.action_repeat)  # per world step (gamma discounts a held decision)
    margin = w.crash_margin(env.n_cavs, env.cfg.lanes, gamma, PlatoonVehicle.BRAKE_MAX)
    if margin > 0:
        return margin
    lo, hi = w.step_bounds(env.cfg.lanes, PlatoonVehicle.BRAKE_MAX)
    why = (f"reward {reward_path(cfg.reward)}: a crash can pay for {env.n_cavs} CAVs at gamma {gamma:.4g} per step "
           f"(crash-free steps are worth as little as {lo:.2f}")
    why += ("; cap gap_error_cap and speed_error_cap)" if lo == -float("inf") else
            f"; collision must exceed {env.n_cavs * (hi - lo / (1 - gamma)):.2f}, is {w.collision})")
    if reward_path(cfg.reward).resolve() != reward_path("paper").resolve():
        raise ConfigError(why)
    log(f"warning: {why}")
    return margin


def default_out(algo: str, scenario: str, seed: int, density=None) -> Path:
    tag = f"_{density}" if density is not None else ""
    return Path("runs/train") / f"{algo}_{scenario}{tag}_s{seed}"


def better(row: dict, best: dict | None) -> bool:
    """Whether evaluation ``row`` beats ``best``: fewer collisions first, then a higher mean reward."""
    return best is None or (row["collision_rate"], -row["mean_reward"]) < (best["collision_rate"],
                                                                          -best["mean_reward"])


class TrainLogger(BaseCallback):
    """Progress bar, per-episode CSV, periodic evaluation (the best so far kept as ``best.zip``, its row in
    ``best.json``: model selection on the validation episodes, never on an evaluation table's seeds) and
    checkpoints."""

    def __init__(self, out: Path, cfg: TrainConfig, total: int, evaluate, steps_per_env_step: int = 1,
                 progress: bool = True, export_actor: bool = False, env_steps_per_step: int = 1):
        super().__init__()
        self.repeat = env_steps_per_step  # world steps per SB3 timestep (a baseline's action_repeat)
        self.export_actor = export_actor  # TriCoD: the actor's numpy weights beside best.zip too
        self.progress = progress
        self.out, self.cfg, self.total, self.evaluate = out, cfg, total, evaluate
        self.k = steps_per_env_step  # SB3 timesteps per platoon step (N for CTDE)
        self.ep_rewards: dict[int, float] = {}
        self.ep_lens: dict[int, int] = {}
        self.bar = None
        self.next_eval = None
        self.next_ckpt = None

    def env_steps(self) -> int:
        return self.num_timesteps * self.repeat // self.k

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        done = self.env_steps()
        self.bar = tqdm(total=self.total, initial=done, unit="step", desc=self.out.name, mininterval=2.0,
                        disable=not self.progress)
        self.next_eval = (done // self.cfg.eval_every + 1) * self.cfg.eval_every
        self.next_ckpt = (done // self.cfg.checkpoint_every + 1) * self.cfg.checkpoint_every
        self._last = done
        best = self.out / "best.json"  # a resumed run compares with the best of its earlier part
        self.best = json.loads(best.read_text()) if best.exists() else None

    def _on_step(self) -> bool:
        rewards = self.locals["rewards"]
        if hasattr(self.training_env, "get_original_reward"):  # VecNormalize (norm_reward): log the reward itself
            rewards = self.training_env.get_original_reward()
        dones = self.locals["dones"]
        infos = self.locals["infos"]
        for i in range(0, len(rewards), self.k):
            self.ep_rewards[i] = self.ep_rewards.get(i, 0.0) + float(rewards[i])
            self.ep_lens[i] = self.ep_lens.get(i, 0) + 1
            if dones[i]:
                m = infos[i].get("episode_metrics", {})
                _append_csv(self.out / "progress.csv", {
                    "env_steps": self.env_steps(), "episode_reward": round(self.ep_rewards[i], 4),
                    # world steps (with action_repeat from the metrics, whose trace holds the initial state too)
                    "episode_length": self.ep_lens[i] if self.repeat == 1 else int(m["steps"]) - 1,
                    "collision": int(bool(m.get("collision", False))),
                    "avg_speed": round(m.get("avg_speed", float("nan")), 3),
                    "avg_headway": round(m.get("avg_headway", float("nan")), 3), "time": round(time.time(), 1)})
                self.ep_rewards[i] = 0.0
                self.ep_lens[i] = 0
        now = self.env_steps()
        self.bar.update(now - self._last)
        self._last = now
        if now >= self.next_eval:
            self.next_eval += self.cfg.eval_every
            row = {"env_steps": now, **self.evaluate(self.model)}
            _append_csv(self.out / "eval.csv", row)
            if better(row, self.best):
                self.best = row
                keep_obs_norm(self.model)
                self.model.save(self.out / "best.zip")
                if self.export_actor:
                    export(self.out / "best.zip", self.model.policy)
                (self.out / "best.json").write_text(json.dumps(row) + "\n")
            self.bar.set_postfix(eval_reward=f"{row['mean_reward']:.1f}")
        if now >= self.next_ckpt:
            self.next_ckpt += self.cfg.checkpoint_every
            keep_obs_norm(self.model)
            self.model.save(self.out / "checkpoint.zip")
            rng_state.save(self.model, self.out)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _append_csv(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def _baseline_model(algo: str, env, cfg: TrainConfig, seed: int):
    from stable_baselines3 import A2C, DQN, PPO

    net = list(cfg.net_arch)
    if algo == "ppo":
        return PPO("MlpPolicy", env, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
                   gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, ent_coef=cfg.beta2, vf_coef=cfg.beta1,
                   policy_kwargs={"net_arch": net}, seed=seed, verbose=0, device="cpu")
    if algo == "a2c":
        return A2C("MlpPolicy", env, learning_rate=cfg.learning_rate, n_steps=min(cfg.n_steps, 16), gamma=cfg.gamma,
                   gae_lambda=cfg.gae_lambda, ent_coef=cfg.beta2, vf_coef=cfg.beta1,
                   policy_kwargs={"net_arch": net}, seed=seed, verbose=0, device="cpu")
    if algo == "dqn":
        # started from the planner (init_policy rule), it explores at the final rate from the start: a uniform
        # joint action changes some CAV's lane in 78 % of the steps and would undo the clone
        eps0 = 0.05 if cfg.init_policy == "rule" else 1.0
        return DQN("MlpPolicy", env, learning_rate=cfg.learning_rate, batch_size=cfg.batch_size, gamma=cfg.gamma,
                   buffer_size=50_000, learning_starts=1000, train_freq=4, target_update_interval=1000,
                   exploration_fraction=0.3, exploration_initial_eps=eps0, exploration_final_eps=0.05,
                   policy_kwargs={"net_arch": net}, seed=seed, verbose=0, device="cpu")
    if algo == "rppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO("MlpLstmPolicy", env, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps,
                            batch_size=cfg.batch_size, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda,
                            ent_coef=cfg.beta2, vf_coef=cfg.beta1,
                            policy_kwargs={"net_arch": net, "lstm_hidden_size": 64}, seed=seed, verbose=0,
                            device="cpu")
    raise ConfigError(f"unknown algorithm {algo!r}; choose one of {list(ALGOS)}")


# a CAV's action probabilities (paper order: LEFT, RIGHT, ACCELERATE, DECELERATE, CRUISE) at the start
BRAKING_PROBS = (0.02, 0.02, 0.03, 0.80, 0.13)  # decelerate first: all-DECELERATE survives (docs/learning.md)
INIT_PROBS = {"conservative": CRUISE_PROBS, "braking": BRAKING_PROBS}


def joint_logits(n_cavs: int, probs=CRUISE_PROBS) -> np.ndarray:
    """Log-probabilities of every joint action (quinary code) when each CAV draws from ``probs``."""
    return np.log(np.asarray(probs, dtype=float))[all_joint_actions(n_cavs)].sum(axis=1)


def start_from(model, n_cavs: int, probs=CRUISE_PROBS) -> None:
    """An actor-critic baseline's first policy: every CAV drawing from ``probs``.  SB3 initialises the action
    head with gain 0.01, so its logits are ~0 and the bias alone sets the first policy; a uniform start over
    the 5^N joint actions changes some CAV's lane in 1 - 0.6^N of the steps (78 % for N = 3)."""
    import torch

    net = getattr(model.policy, "action_net", None)
    if net is None:
        raise ConfigError(f"init_policy: {type(model).__name__} has no action head to set (ppo, a2c, rppo)")
    with torch.no_grad():
        net.bias.copy_(torch.as_tensor(joint_logits(n_cavs, probs), dtype=net.bias.dtype))


CLONEABLE = ("ppo", "a2c", "rppo", "dqn")  # the baselines init_policy rule can start from the planner


def clone_rule(model, algo: str, scenario: str, density, cfg: TrainConfig, n_cavs, out: Path, log=print) -> dict:
    """``init_policy: rule``: the baseline's first policy (and critic) fitted to the rule planner's joint
    actions (``agents.imitation``); with ``norm_obs`` the observation statistics start as the demonstrations'.
    Writes ``clone.json`` (accuracy, value error, demonstrations that collided)."""
    if algo not in CLONEABLE:
        raise ConfigError(f"init_policy rule: {algo} has no policy to clone into ({', '.join(CLONEABLE)})")
    demo_env = JointActionEnv(make_env(scenario, density, cfg, n_cavs), cfg.action_repeat, cfg.baseline_obs)
    obs, acts, rets, crashed, lengths = demonstrations(demo_env, cfg.clone_episodes, cfg.gamma)
    venv = model.get_vec_normalize_env()
    if venv is not None and venv.norm_obs:
        venv.obs_rms.mean, venv.obs_rms.var, venv.obs_rms.count = obs.mean(0), obs.var(0), float(len(obs))
        obs = venv.normalize_obs(obs)
    if venv is not None and venv.norm_reward:  # the critic learns returns in the normalised scale
        rets = rets / np.sqrt(venv.ret_rms.var + venv.epsilon)
    row = clone_into(model, obs, acts, rets, epochs=cfg.clone_epochs, lengths=lengths) | {
        "episodes": cfg.clone_episodes, "collided": crashed}
    (out / "clone.json").write_text(json.dumps(row) + "\n")
    log(f"init_policy rule: cloned {row}")
    return row


def evaluate_policy_fn(algo: str, scenario: str, density, cfg: TrainConfig, n_cavs=None):
    """A function model -> {mean_reward, std_reward, collision_rate} over ``cfg.eval_episodes``."""

    def evaluate(model) -> dict:
        env = make_env(scenario, density, cfg, n_cavs)
        eps = play_episodes(env, make_model_policy(algo, model), range(100_000, 100_000 + cfg.eval_episodes))
        # (make_model_policy holds each decision for the model's action_repeat, set in train)
        rewards = [e["reward"] for e in eps]
        coll = [e["collision"] for e in eps]
        return {"mean_reward": round(float(np.mean(rewards)), 4), "std_reward": round(float(np.std(rewards)), 4),
                "collision_rate": round(float(np.mean(coll)), 4)}

    return evaluate


def baseline_env(scenario: str, density, cfg: TrainConfig, n_cavs=None, seed: int = 0):
    """A baseline's training environment (joint actions on the global observation; with ``norm_reward``
    wrapped in VecNormalize, rewards only) and its platoon size."""
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(JointActionEnv(make_env(scenario, density, cfg, n_cavs), cfg.action_repeat, cfg.baseline_obs))
    env.reset(seed=seed)
    n = env.unwrapped.n_cavs
    if cfg.norm_reward or cfg.norm_obs:
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        env = VecNormalize(DummyVecEnv([lambda e=env: e]), norm_obs=cfg.norm_obs, norm_reward=cfg.norm_reward,
                           gamma=cfg.gamma)
    return env, n


def keep_obs_norm(model) -> None:
    """Copy the training env's observation statistics into the model (``obs_norm``), so that a saved
    checkpoint normalises its observations as in training (``agents.policies.ModelPolicy``)."""
    venv = model.get_vec_normalize_env()
    if venv is not None and venv.norm_obs:
        model.obs_norm = {"mean": venv.obs_rms.mean.copy(), "var": venv.obs_rms.var.copy(),
                          "count": float(venv.obs_rms.count), "clip": float(venv.clip_obs),
                          "epsilon": float(venv.epsilon)}


def restore_obs_norm(model) -> None:
    """A resumed training continues from the checkpoint's observation statistics."""
    venv, norm = model.get_vec_normalize_env(), getattr(model, "obs_norm", None)
    if venv is not None and venv.norm_obs and norm is not None:
        venv.obs_rms.mean, venv.obs_rms.var = norm["mean"].copy(), norm["var"].copy()
        venv.obs_rms.count = norm["count"]


def train_task(args: tuple) -> str:
    """One training of a sweep (``bench train --seeds``): ``train(*args)`` without a progress bar."""
    algo, scenario, seed, steps, out, cfg, density = args
    return str(train(algo, scenario, seed, steps, out, cfg, density=density, progress=False))


def train(algo: str, scenario: str, seed: int, steps: int | None, out: Path | None, cfg: TrainConfig,
          density=None, n_cavs: int | None = None, progress: bool = True) -> Path:
    if algo not in ALGOS:
        raise ConfigError(f"unknown algorithm {algo!r}; choose one of {list(ALGOS)}")
    import torch

    torch.set_num_threads(1)  # small networks: more threads only contend with the simulator
    total = steps or cfg.total_steps
    out = Path(out) if out else default_out(algo, scenario, seed, density)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "checkpoint.zip"
    check_reward(cfg, make_env(scenario, density, cfg, n_cavs))
    k, repeat = 1, cfg.action_repeat
    if algo == "tricod":
        if repeat != 1:
            raise ConfigError(f"action_repeat {repeat}: only for the baselines (TriCoD decides at every step)")
        if cfg.init_policy != "uniform":
            raise ConfigError(f"init_policy {cfg.init_policy}: only for the baselines ppo, a2c, rppo (TriCoD's "
                              "actor starts uniform; its mask keeps it safe)")

        vec = make_vec_env(scenario, density, seed, cfg, n_cavs)
        k = vec.n_cavs
        model = make_tricod_model(vec, cfg, seed)
        if ckpt.exists():
            model = model_class(algo).load(ckpt, env=vec, device="cpu")
            rng_state.restore(model, out)
    else:
        env, n = baseline_env(scenario, density, cfg, n_cavs, seed)
        model = _baseline_model(algo, env, cfg, seed)
        if cfg.init_policy == "rule" and not ckpt.exists():
            clone_rule(model, algo, scenario, density, cfg, n_cavs, out)
        elif cfg.init_policy in INIT_PROBS:
            start_from(model, n, INIT_PROBS[cfg.init_policy])
        if ckpt.exists():
            model = model_class(algo).load(ckpt, env=env, device="cpu")
            restore_obs_norm(model)
            rng_state.restore(model, out)
        model.action_repeat = repeat  # saved with the model (SB3 saves its attributes): evaluations replay it
        model.baseline_obs = cfg.baseline_obs  # likewise: evaluations build the observation it was trained on
    done_steps = model.num_timesteps * repeat // k
    remaining = total - done_steps
    if remaining > 0:
        cb = TrainLogger(out, cfg, total, evaluate_policy_fn(algo, scenario, density, cfg, n_cavs), k, progress,
                         export_actor=algo == "tricod", env_steps_per_step=repeat)
        model.learn(total_timesteps=-(-remaining * k // repeat), callback=cb, reset_num_timesteps=False)
    keep_obs_norm(model)
    model.save(out / "checkpoint.zip")
    rng_state.save(model, out)
    model.save(out / "final.zip")
    if algo == "tricod":  # the actor as numpy weights: agent processes run it without torch

        export(out / "final.zip", model.policy)
        export(out / "checkpoint.zip", model.policy)
    model.get_env().close()
    return out
