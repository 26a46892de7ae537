"""A baseline's first policy cloned from the rule planner (``init_policy: rule``; docs/learning.md).

Trained from scratch, the joint-action baselines crash within seconds of every reset and never find the
few action sequences that keep a platoon at 8 m gaps intact; from the braking start they stand still.  The
rule planner (``agents.policies.RuleBasedPolicy``: each CAV brakes for a short time gap to the vehicle ahead
in its lane, speeds up when free) drives and survives every development episode, so a baseline can start
from it, as learning from demonstrations does: behaviour cloning of the planner's joint actions on the
global observation (cross-entropy), and the critic fitted to the discounted returns of the same episodes
under the training reward, so that the first policy updates see sensible advantages.  RecurrentPPO's LSTM
policy is fitted the same way, one demonstration episode per sequence.  DQN has no actor: its Q-network is
fitted as in learning from demonstrations for Q-learning (DQfD, Hester et al. 2018), Q of the planner's
action regressed on the return and the planner's action put on top (``q_loss``), so that its greedy action
is the planner's.  The episodes use their own seeds (``CLONE_SEED0`` on), none of the evaluation tables' or
the validation's.
"""

from __future__ import annotations

import numpy as np

from agents.policies import RuleBasedPolicy
from world.actions import encode_joint

# the clone's Adam step size.  The LSTM and the Q-network fit slower: traffic_accident's 30 demonstrations,
# 60 epochs, accuracy 0.66 (rppo) at 1e-3, 0.83 at 3e-3; dqn 0.81 at 3e-3 (ppo: 0.81 at 1e-3)
CLONE_LR = {"ppo": 1e-3, "rppo": 3e-3, "dqn": 3e-3}
CLONE_SEED0 = 200_000  # seeds of the demonstration episodes (validation: 100_000 on; tables: below 2_000)


def demonstrations(env, episodes: int, gamma: float, seed0: int = CLONE_SEED0):
    """The rule planner's episodes in ``env`` (a ``JointActionEnv``): global observations (T, D), joint action
    codes (T,), discounted returns (T,), how many episodes collided, and each episode's length (in order)."""
    planner = RuleBasedPolicy()
    obs_l, act_l, ret_l, crashed, lengths = [], [], [], 0, []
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
        lengths.append(len(rewards))
        g, out = 0.0, []
        for r in reversed(rewards):
            g = r + gamma * g
            out.append(g)
        ret_l.extend(reversed(out))
    return (np.asarray(obs_l, dtype=np.float32), np.asarray(act_l, dtype=np.int64),
            np.asarray(ret_l, dtype=np.float32), crashed, lengths)


def clone_into(model, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray, epochs: int = 30,
               lr: float | None = None, batch: int = 256, seed: int = 0, lengths=None) -> dict:
    """Fit an SB3 policy to the demonstrations: an actor-critic (ppo, a2c) by cross-entropy on the joint action
    and squared error of the value on the return; RecurrentPPO likewise, one episode (``lengths``) per sequence;
    DQN's Q-network by ``q_loss``.  ``obs`` as the policy sees it (normalised if the env normalises).  Returns
    the final accuracy (greedy action = the planner's) and value error.  ``lr`` defaults to ``CLONE_LR``."""
    import torch as th

    policy = model.policy
    kind = policy_kind(policy)
    lr = lr or CLONE_LR[kind]
    x, a, g = th.as_tensor(obs), th.as_tensor(actions), th.as_tensor(returns)
    scale = max(float(g.var()), 1.0)
    if kind == "rppo":  # one whole episode per step, episodes in random order
        if lengths is None or sum(lengths) != len(x):
            raise ValueError(f"clone_into: a recurrent policy needs the episode lengths of its {len(x)} samples")
        batches = [slice(e - n, e) for n, e in zip(lengths, np.cumsum(lengths))]
    else:  # minibatches of shuffled samples
        batches = np.array_split(np.arange(len(x)), max(1, len(x) // batch))
    rng = np.random.default_rng(seed)
    opt = th.optim.Adam(policy.parameters(), lr=lr)
    policy.set_training_mode(True)
    for _ in range(epochs):
        if kind == "rppo":
            groups = [batches[k] for k in rng.permutation(len(batches))]
        else:
            perm = rng.permutation(len(x))
            groups = [perm[idx] for idx in batches]
        for idx in groups:
            loss = _loss(policy, kind, x[idx], a[idx], g[idx], scale)
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.set_training_mode(False)
    if kind == "dqn":  # the target network starts as the fitted one
        policy.q_net_target.load_state_dict(policy.q_net.state_dict())
    with th.no_grad():
        whole = batches if kind == "rppo" else [slice(None)]  # a recurrent policy: episode by episode
        parts = [_greedy_and_value(policy, kind, x[idx], a[idx]) for idx in whole]
        greedy, value = th.cat([p[0] for p in parts]), th.cat([p[1] for p in parts])
        acc = float((greedy == a).float().mean())
        v_err = float(((value - g) ** 2).mean().sqrt())
    return {"accuracy": round(acc, 4), "value_rmse": round(v_err, 3), "samples": int(len(x))}


def q_loss(q, a, g, scale: float, temperature: float = 0.1):
    """The supervised loss of a Q-network's values ``q`` (B, A) on demonstrations: Q of the planner's action
    ``a`` regressed on the return ``g`` (scaled by the returns' variance ``scale``), and cross-entropy of the
    planner's action under softmax(Q / T), T a tenth of the returns' standard deviation, which puts the
    planner's action on top.  (DQfD's large-margin hinge in its place stops once the margin holds: 0.69
    accuracy on traffic_accident's demonstrations against 0.81 with this.)"""
    import torch as th

    qa = q.gather(1, a.view(-1, 1)).squeeze(1)
    t = temperature * scale ** 0.5
    return 0.5 * ((qa - g) ** 2).mean() / scale + th.nn.functional.cross_entropy(q / t, a)


def policy_kind(policy) -> str:
    """Which clone an SB3 policy takes: "dqn" (a Q-network), "rppo" (an LSTM actor-critic) or "ppo" (an
    actor-critic: ppo, a2c)."""
    return "dqn" if hasattr(policy, "q_net") else "rppo" if hasattr(policy, "lstm_actor") else "ppo"


def _loss(policy, kind, x, a, g, scale):
    if kind == "dqn":
        return q_loss(policy.q_net(x), a, g, scale)
    if kind == "rppo":
        values, log_prob, _ = policy.evaluate_actions(x, a, *_fresh_state(policy, len(x)))
    else:
        values, log_prob, _ = policy.evaluate_actions(x, a)
    return -log_prob.mean() + 0.5 * ((values.flatten() - g) ** 2).mean() / scale


def _fresh_state(policy, n: int):
    """A recurrent policy's arguments for one whole episode of ``n`` steps: zero LSTM states (as at a reset)
    and no episode start inside it."""
    import torch as th
    from sb3_contrib.common.recurrent.type_aliases import RNNStates

    shape = (policy.lstm_actor.num_layers, 1, policy.lstm_actor.hidden_size)
    zeros = (th.zeros(shape), th.zeros(shape))
    return RNNStates(zeros, zeros), th.zeros(n)


def _greedy_and_value(policy, kind, x, a):
    """The policy's greedy joint action and its value estimate of each observation in ``x``."""
    if kind == "dqn":
        q = policy.q_net(x)
        return q.argmax(dim=1), q.gather(1, a.view(-1, 1)).squeeze(1)
    if kind == "rppo":
        states, starts = _fresh_state(policy, len(x))
        dist, _ = policy.get_distribution(x, states.pi, starts)
        return dist.distribution.probs.argmax(dim=1), policy.predict_values(x, states.vf, starts).flatten()
    return policy.get_distribution(x).distribution.probs.argmax(dim=1), policy.predict_values(x).flatten()
