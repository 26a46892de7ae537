"""A baseline's first policy cloned from the rule planner (``init_policy: rule``; docs/learning.md).

Trained from scratch, the joint-action baselines crash within seconds of every reset and never find the
few action sequences that keep a platoon at 8 m gaps intact; from the braking start they stand still.  The
rule planner (``agents.policies.RuleBasedPolicy``: each CAV brakes for a short time gap to the vehicle ahead
in its lane, speeds up when free) drives and survives every development episode, so a baseline can start
from it, as learning from demonstrations does: behaviour cloning of the planner's joint actions on the
global observation (cross-entropy), and the critic fitted to the discounted returns of the same episodes
under the training reward, so that the first policy updates see sensible advantages.  The episodes use
their own seeds (``CLONE_SEED0`` on), none of the evaluation tables' or the validation's.
"""

from __future__ import annotations

import numpy as np

from agents.policies import RuleBasedPolicy
from world.actions import encode_joint

CLONE_SEED0 = 200_000  # seeds of the demonstration episodes (validation: 100_000 on; tables: below 2_000)


def demonstrations(env, episodes: int, gamma: float, seed0: int = CLONE_SEED0):
    """The rule planner's episodes in ``env`` (a ``JointActionEnv``): global observations (T, D), joint action
    codes (T,), discounted returns (T,), and how many episodes collided."""
    planner = RuleBasedPolicy()
    obs_l, act_l, ret_l, crashed = [], [], [], 0
    world = env.unwrapped
    for k in range(episodes):
        obs, _ = env.reset(seed=seed0 + k)
        rewards, done = [], False
        while not done:
            local = world.observation()
            code = encode_joint([int(np.argmax(planner.probs(local[v]))) for v in range(world.n_cavs)])
            obs_l.append(obs)
            act_l.append(code)
            obs, r, term, trunc, info = env.step(code)
            rewards.append(r)
            done = term or trunc
        crashed += bool(info["episode_metrics"].get("collision", False))
        g, out = 0.0, []
        for r in reversed(rewards):
            g = r + gamma * g
            out.append(g)
        ret_l.extend(reversed(out))
    return (np.asarray(obs_l, dtype=np.float32), np.asarray(act_l, dtype=np.int64),
            np.asarray(ret_l, dtype=np.float32), crashed)


def clone_into(model, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray, epochs: int = 30,
               lr: float = 1e-3, batch: int = 256, seed: int = 0) -> dict:
    """Fit an actor-critic SB3 policy (ppo, a2c) to the demonstrations: cross-entropy on the joint action,
    mean squared error of the value on the return.  ``obs`` as the policy sees it (normalised if the env
    normalises).  Returns the final accuracy (argmax = the planner's action) and value error."""
    import torch as th

    policy = model.policy
    rng = np.random.default_rng(seed)
    x, a, g = th.as_tensor(obs), th.as_tensor(actions), th.as_tensor(returns)
    opt = th.optim.Adam(policy.parameters(), lr=lr)
    policy.set_training_mode(True)
    for _ in range(epochs):
        for idx in np.array_split(rng.permutation(len(x)), max(1, len(x) // batch)):
            values, log_prob, _ = policy.evaluate_actions(x[idx], a[idx])
            loss = -log_prob.mean() + 0.5 * ((values.flatten() - g[idx]) ** 2).mean() / max(float(g.var()), 1.0)
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.set_training_mode(False)
    with th.no_grad():
        dist = policy.get_distribution(x)
        acc = float((dist.distribution.probs.argmax(dim=1) == a).float().mean())
        v_err = float(((policy.predict_values(x).flatten() - g) ** 2).mean().sqrt())
    return {"accuracy": round(acc, 4), "value_rmse": round(v_err, 3), "samples": int(len(x))}
