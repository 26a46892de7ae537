import csv
import json

import numpy as np
import pytest
import torch as th

from agents.checkpoints import ActorPolicy, load_model
from agents.ctde import (
    MASKED_LOGIT,
    actor_probs_for_env,
    agent_vectors,
    make_tricod_model,
)
from agents.ctde_vec import make_vec_env
from agents.train_config import load_train_config
from agents.training import better, train
from world.env import PlatoonEnv
from world.typed_config import ConfigError

TINY = dict(n_steps=32, batch_size=32, eval_every=100, checkpoint_every=100, eval_episodes=1, duration=3.0,
            n_envs=1)


@pytest.mark.parametrize("algo", ["tricod", "dqn", "a2c", "ppo", "rppo"])
def test_smoke_training_every_algorithm(tmp_path, algo):
    cfg = load_train_config(**TINY)
    out = train(algo, "human_interference", 0, 120, tmp_path / algo, cfg)
    assert (out / "final.zip").is_file() and (out / "progress.csv").is_file() and (out / "eval.csv").is_file()
    rows = (out / "progress.csv").read_text().strip().splitlines()
    assert len(rows) >= 2 and rows[0].startswith("env_steps,episode_reward")
    _assert_best_is_the_best_evaluation(out, algo)
    # resumable: a second call continues from the checkpoint up to the new budget
    train(algo, "human_interference", 0, 180, tmp_path / algo, cfg)
    m = load_model(out / "checkpoint.zip", algo)
    k = 3 if algo == "tricod" else 1
    assert m.num_timesteps // k >= 180
    _assert_best_is_the_best_evaluation(out, algo)  # over the evaluations of both calls


def _assert_best_is_the_best_evaluation(out, algo):
    evals = list(csv.DictReader((out / "eval.csv").open()))
    best = json.loads((out / "best.json").read_text())
    assert len(evals) >= 1 and (out / "best.zip").is_file()
    key = min((float(r["collision_rate"]), -float(r["mean_reward"])) for r in evals)
    assert key == (best["collision_rate"], -best["mean_reward"])
    assert load_model(out / "best.zip", algo).num_timesteps > 0


def test_the_best_evaluation_is_fewest_collisions_then_highest_reward():
    a = {"collision_rate": 0.0, "mean_reward": -50.0}
    b = {"collision_rate": 0.33, "mean_reward": 80.0}
    c = {"collision_rate": 0.0, "mean_reward": -10.0}
    assert better(a, None) and better(a, b) and not better(b, a) and better(c, a) and not better(a, a)


def test_mask_zero_probability_in_rollout_and_update():
    cfg = load_train_config(**TINY)
    vec = make_vec_env("traffic_accident", None, 0, cfg)
    model = make_tricod_model(vec, cfg, 0)
    obs = vec.reset()
    obs[:, -5:] = np.array([1, 0, 1, 0, 1], np.float32)  # LEFT allowed, RIGHT and DECELERATE masked
    t = th.as_tensor(obs)
    dist = model.policy.get_distribution(t)
    p = dist.distribution.probs.detach().numpy()
    assert np.all(p[:, [1, 3]] < 1e-30) and np.allclose(p.sum(axis=1), 1.0)
    for _ in range(50):  # rollout path: forward() never samples a masked action
        a, _, _ = model.policy(t)
        assert not np.isin(a.numpy(), [1, 3]).any()
    # update path: evaluate_actions sees the same mask (masked actions get ~ -1e8 log-prob)
    _, logp, _ = model.policy.evaluate_actions(t, th.tensor([1] * len(obs)))
    assert np.all(logp.detach().numpy() < MASKED_LOGIT / 10)
    _, logp_ok, _ = model.policy.evaluate_actions(t, th.tensor([4] * len(obs)))
    assert np.all(np.isfinite(logp_ok.detach().numpy())) and np.all(logp_ok.detach().numpy() > -50)


def test_checkpoint_round_trip_and_decentralized_actor(tmp_path):
    cfg = load_train_config(**TINY)
    out = train("tricod", "human_interference", 1, 64, tmp_path / "t", cfg)
    model = load_model(out / "final.zip", "tricod")
    env = PlatoonEnv(scenario="human_interference")
    env.reset(seed=4)
    central = actor_probs_for_env(model, env, use_mask=False)
    actor = ActorPolicy.load(out / "final.zip")
    for i in range(env.n_cavs):
        local = env.observation()[i]
        assert np.array_equal(actor.probs(local), central[i].astype(float))
    vecs = agent_vectors(env.observation(), np.ones((3, 5), bool))
    assert vecs.shape == (3, actor.local_dim + actor.global_dim + 5)


def test_bad_checkpoints_fail_clearly(tmp_path):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="bad.zip.*not a checkpoint"):
        load_model(bad, "tricod")
    with pytest.raises(ConfigError, match="no such file"):
        load_model(tmp_path / "missing.zip", "ppo")
    cfg = load_train_config(**TINY)
    out = train("ppo", "human_interference", 0, 64, tmp_path / "p", cfg)
    env4 = PlatoonEnv(scenario="human_interference", n_cavs=4)
    with pytest.raises(ConfigError, match="observation size"):
        load_model(out / "final.zip", "ppo", env=env4)
    with pytest.raises(ConfigError, match="not a TriCoD policy"):
        ActorPolicy(load_model(out / "final.zip", "ppo"), out / "final.zip")


def test_tricod_with_platoon_envs_in_worker_processes(tmp_path):
    cfg = load_train_config(**{**TINY, "n_envs": 2})
    vec = make_vec_env("human_interference", None, 0, cfg)
    try:
        obs = vec.reset()
        assert obs.shape == (6, vec.observation_space.shape[0])  # 2 platoons x 3 CAVs
        assert np.all(obs[:, -5:].sum(axis=1) >= 1)  # every CAV has an allowed action
        # SB3's VecEnv interface reaches the platoon env behind each CAV index (it did nothing before)
        assert vec.get_attr("n_cavs") == [3] * 6
        vec.set_attr("probe", 7, indices=[3])
        assert vec.get_attr("probe", indices=[4]) == [7]  # CAV 4 shares platoon 1 with CAV 3
        assert [o.shape for o in vec.env_method("observation", indices=[0, 5])] == [(3, 10, 6)] * 2  # N x K x 6
        with pytest.raises(RuntimeError, match="platoon worker 0: get_attr 'nope'"):
            vec.get_attr("nope", indices=[0])
    finally:
        vec.close()
    out = train("tricod", "human_interference", 0, 100, tmp_path / "sub", cfg)
    assert load_model(out / "final.zip", "tricod").num_timesteps // 3 >= 100


def test_training_reward_is_crash_never_pays_and_a_paying_crash_is_refused(tmp_path, capsys):
    from agents.train_config import make_env
    from agents.training import check_reward

    cfg = load_train_config(**TINY)
    env = make_env("human_interference", None, cfg)
    assert cfg.reward == "crash_never_pays" and env.cfg.reward.gap_error_cap == 20.0
    assert env.cfg.reward.collision == 20.0 and check_reward(cfg, env) > 0
    # the paper's weights: trained for comparison, with a warning that names why
    paper = load_train_config(**TINY, reward="paper")
    env_p = make_env("human_interference", None, paper)
    assert env_p.cfg.reward.collision == 5.0 and env_p.cfg.reward.gap_error_cap is None
    warned = []
    assert check_reward(paper, env_p, log=warned.append) == -np.inf
    assert "a crash can pay" in warned[0] and "gap_error_cap" in warned[0]
    # capped but w_C too low: refused, naming the file and the collision weight needed
    bad = tmp_path / "low.yaml"
    bad.write_text("collision: 5.0\ngap_error_cap: 20.0\nspeed_error_cap: 5.0\n")
    with pytest.raises(ConfigError, match=r"low.yaml: a crash can pay .* collision must exceed 12.85, is 5.0"):
        train("tricod", "human_interference", 0, 10, tmp_path / "x", load_train_config(**TINY, reward=str(bad)))
    with pytest.raises(ConfigError, match="nope.yaml: no such file"):
        load_train_config(**TINY, reward="nope") and make_env("human_interference", None,
                                                               load_train_config(**TINY, reward="nope"))


def test_bench_validate_reads_reward_files(tmp_path):
    from bench.orchestration.validate import validate_file

    assert "a crash never pays (margin 2.38)" in validate_file("configs/reward/crash_never_pays.yaml")
    assert "a crash can pay" in validate_file("configs/reward/paper.yaml")
    bad = tmp_path / "r.yaml"
    bad.write_text("collision: 20.0\ngap_error_cap: -1\n")
    with pytest.raises(ConfigError, match="gap_error_cap"):
        validate_file(bad)


def test_bench_validate_reads_every_shipped_training_config(tmp_path):
    """Every ``configs/train/*.yaml`` is recognised as a training config and checked (a recipe that sets only
    gamma, reward and init_policy too); a bad value names its key."""
    from pathlib import Path

    from bench.orchestration.validate import validate_file

    files = sorted(Path("configs/train").glob("*.yaml"))
    assert len(files) >= 5
    for f in files:
        assert validate_file(f) == f"{f}: training config OK"
    bad = tmp_path / "t.yaml"
    bad.write_text("gamma: 0.97\naction_repeat: 0\n")
    with pytest.raises(ConfigError, match="action_repeat"):
        validate_file(bad)


def test_a_baseline_can_start_from_the_conservative_policy():
    """``init_policy``: PPO's first policy is every CAV's conservative (braking) proposal, all cruise (all
    decelerate) the most probable joint action at 0.8^3; uniform stays SB3's start; DQN has no such head."""
    from stable_baselines3 import DQN, PPO

    from agents.training import BRAKING_PROBS, JointActionEnv, start_from
    from world.actions import CRUISE, DECELERATE, encode_joint

    env = JointActionEnv(PlatoonEnv(scenario="human_interference"))
    obs, _ = env.reset(seed=0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0, device="cpu")
    before = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution.probs[0].detach()
    assert float(before.max()) < 2.0 / 125  # SB3's start: close to uniform over the 125 joint actions
    start_from(model, 3)
    p = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution.probs[0].detach().numpy()
    assert int(np.argmax(p)) == encode_joint([CRUISE] * 3) and abs(p.max() - 0.8**3) < 0.01
    assert abs(p.sum() - 1.0) < 1e-5
    start_from(model, 3, BRAKING_PROBS)
    p = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution.probs[0].detach().numpy()
    assert int(np.argmax(p)) == encode_joint([DECELERATE] * 3) and abs(p.max() - 0.8**3) < 0.01
    with pytest.raises(ConfigError, match="no action head"):
        start_from(DQN("MlpPolicy", env, seed=0, device="cpu", buffer_size=100), 3)
    with pytest.raises(ConfigError, match="init_policy"):
        load_train_config(init_policy="greedy")


def test_norm_reward_scales_what_the_baseline_learns_from_not_what_is_logged(tmp_path):
    """``norm_reward``: the baseline learns from rewards divided by the running std of the return (VecNormalize,
    observations untouched); progress.csv still logs the environment's own reward.  With a learning rate too
    small to change any sampled action, the first episode's logged reward is the same with and without."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.training import baseline_env

    env, n = baseline_env("human_interference", None, load_train_config(**TINY, norm_reward=True))
    assert isinstance(env, VecNormalize) and env.norm_reward and not env.norm_obs and n == 3
    env.reset()
    _, r, _, _ = env.step(np.array([0]))
    assert r[0] != env.get_original_reward()[0]  # what the model sees is scaled
    assert not isinstance(baseline_env("human_interference", None, load_train_config(**TINY))[0], VecNormalize)
    first = {}
    for norm in (False, True):
        cfg = load_train_config(**TINY, learning_rate=1e-7, norm_reward=norm)
        out = train("ppo", "human_interference", 0, 100, tmp_path / str(norm), cfg)
        first[norm] = float(next(csv.DictReader((out / "progress.csv").open()))["episode_reward"])
    assert first[True] == pytest.approx(first[False], abs=1e-3), first
    assert abs(first[True]) > 1.0  # a reward the normalisation would have changed


def test_action_repeat_holds_each_joint_decision_and_evaluations_replay_it(tmp_path):
    """``action_repeat``: one baseline decision is the joint action held for k world steps, their rewards
    summed; k is saved in the checkpoint, so an evaluation (``make_model_policy``) asks the model once per k
    steps; progress.csv counts world steps; TriCoD refuses it."""
    from agents.policies import make_model_policy, play_episodes
    from agents.training import JointActionEnv
    from world.actions import DECELERATE, encode_joint

    held = JointActionEnv(PlatoonEnv(scenario="human_interference"), repeat=3)
    plain = PlatoonEnv(scenario="human_interference")
    held.reset(seed=0)
    plain.reset(seed=0)
    obs, r, *_ = held.step(encode_joint([DECELERATE] * 3))
    rewards = [plain.step([DECELERATE] * 3)[1] for _ in range(3)]
    assert np.array_equal(obs, plain.observation().reshape(-1)) and r == pytest.approx(sum(rewards))
    assert held.unwrapped.steps == plain.steps == 3

    cfg = load_train_config(**TINY, action_repeat=3, gamma=0.5)  # 0.79 per world step: crash_never_pays holds
    out = train("ppo", "human_interference", 0, 96, tmp_path / "rep", cfg)
    model = load_model(out / "final.zip", "ppo")
    assert model.action_repeat == 3 and model.num_timesteps * 3 >= 96
    first = next(csv.DictReader((out / "progress.csv").open()))
    steps, length = int(first["env_steps"]), int(first["episode_length"])  # world steps, not decisions:
    assert steps % 3 == 0 and 0 <= steps - length < 3 and length > 15  # the last decision cut short by the end
    asked = []
    predict = model.predict
    model.predict = lambda *a, **kw: asked.append(1) or predict(*a, **kw)
    env = PlatoonEnv(scenario="human_interference", overrides={"duration": 3.0})
    ep = play_episodes(env, make_model_policy("ppo", model), [5])[0]
    assert env.steps == ep["steps"] - 1 and len(asked) == -(-env.steps // 3)
    with pytest.raises(ConfigError, match="action_repeat 3: only for the baselines"):
        train("tricod", "human_interference", 0, 10, tmp_path / "t", cfg)


def test_norm_obs_standardises_what_the_baseline_sees_and_the_checkpoint_carries_the_statistics(tmp_path):
    """``norm_obs``: the baseline sees observations standardised by their running mean and std (VecNormalize);
    the statistics are saved in the checkpoint (``obs_norm``), so a loaded model plays exactly as the live one
    did at the end of training, on the observations it was trained on."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.policies import make_model_policy
    from agents.training import baseline_env

    env, _ = baseline_env("human_interference", None, load_train_config(**TINY, norm_obs=True))
    assert isinstance(env, VecNormalize) and env.norm_obs and not env.norm_reward
    cfg = load_train_config(**TINY, norm_obs=True)
    out = train("ppo", "human_interference", 0, 200, tmp_path / "n", cfg)
    model = load_model(out / "final.zip", "ppo")
    norm = model.obs_norm
    assert norm["count"] > 200 and norm["var"].shape == norm["mean"].shape == model.observation_space.shape
    assert np.all(norm["var"] >= 0) and np.any(norm["var"] > 1e-6)
    policy = make_model_policy("ppo", model)
    world = PlatoonEnv(scenario="human_interference")
    world.reset(seed=5)
    raw = world.observation().reshape(1, -1)
    z = policy.normalize(raw)
    expect = np.clip((raw - norm["mean"]) / np.sqrt(norm["var"] + norm["epsilon"]), -norm["clip"], norm["clip"])
    assert np.allclose(z, expect, atol=1e-6) and not np.allclose(z, raw)
    # the action is the model's on the standardised observation, not on the raw one
    from world.actions import decode_joint

    a = int(model.predict(z, deterministic=True)[0][0])
    assert list(policy.act(world)) == list(decode_joint(a, 3))
    # a resumed training starts from the saved statistics
    from agents.training import restore_obs_norm

    env2, _ = baseline_env("human_interference", None, cfg)
    model.set_env(env2)
    restore_obs_norm(model)
    assert np.array_equal(env2.obs_rms.mean, norm["mean"]) and env2.obs_rms.count == norm["count"]


def test_init_policy_rule_clones_the_rule_planner_into_the_baseline_before_it_learns(tmp_path):
    """``init_policy: rule``: before PPO's first update its policy is fitted to the rule planner's joint actions
    (behaviour cloning on demonstration episodes of their own seeds) and its critic to their returns; the saved
    checkpoint, with its observation statistics, acts as the planner did.  TriCoD is never cloned."""
    from agents.imitation import CLONE_SEED0, clone_into, demonstrations
    from agents.policies import RuleBasedPolicy, make_model_policy
    from agents.train_config import make_env
    from agents.training import JointActionEnv, _baseline_model, clone_rule
    from world.actions import encode_joint

    cfg = load_train_config(**TINY, gamma=0.99, reward="crash_heavy_g099", init_policy="rule", clone_episodes=2,
                            norm_obs=True)
    out = train("ppo", "human_interference", 0, 64, tmp_path / "r", cfg)
    row = json.loads((out / "clone.json").read_text())
    assert row["accuracy"] > 0.9 and row["collided"] == 0 and row["samples"] >= 2 * 40
    model = load_model(out / "final.zip", "ppo")
    assert model.obs_norm["count"] >= row["samples"]  # the statistics started as the demonstrations'
    # with a learning rate too small for PPO to move it, the checkpoint acts as the planner did
    cfg_still = load_train_config(**TINY, learning_rate=1e-7, gamma=0.99, reward="crash_heavy_g099",
                                  init_policy="rule", clone_episodes=4, norm_obs=True)
    model = load_model(train("ppo", "human_interference", 0, 32, tmp_path / "s", cfg_still) / "final.zip", "ppo")
    env = JointActionEnv(make_env("human_interference", None, cfg_still))
    obs, acts, rets, _, lengths = demonstrations(env, 4, 0.99)  # the demonstrations it was cloned from
    pred = model.predict(make_model_policy("ppo", model).normalize(obs), deterministic=True)[0]
    assert np.mean(pred == acts) > 0.8  # the saved checkpoint, its saved statistics (updated by 32 steps since)
    planner = RuleBasedPolicy()
    env.reset(seed=CLONE_SEED0)
    first = encode_joint([int(np.argmax(planner.probs(o))) for o in env.unwrapped.observation()])
    assert acts[0] == first and len(rets) == len(acts) and rets[-1] == pytest.approx(rets[-1])
    # the critic learned the returns: far closer than a constant guess
    fresh = _baseline_model("ppo", env, cfg_still, 0)
    before = clone_into(fresh, obs, acts, rets, epochs=0)
    after = clone_into(fresh, obs, acts, rets, epochs=20)
    assert after["value_rmse"] < 0.5 * before["value_rmse"] and after["accuracy"] > before["accuracy"]
    assert sum(lengths) == len(acts) and len(lengths) == 4
    with pytest.raises(ConfigError, match="init_policy rule"):
        clone_rule(fresh, "tricod", "human_interference", None, cfg, None, tmp_path)


@pytest.mark.parametrize("algo", ["rppo", "dqn"])
def test_init_policy_rule_clones_the_planner_into_recurrent_ppo_and_dqn(tmp_path, algo):
    """RecurrentPPO's LSTM policy is cloned one demonstration episode per sequence (from the zero state it
    starts every episode with), DQN's Q-network as in DQfD (the planner's action on top of softmax(Q / T), its
    Q on the return); the greedy action becomes the planner's.  A cloned DQN explores at 5 % from its first step
    and its target network starts as the fitted one."""
    from agents.imitation import clone_into, demonstrations
    from agents.train_config import make_env
    from agents.training import JointActionEnv, _baseline_model

    cfg = load_train_config(**TINY, gamma=0.99, reward="crash_heavy_g099", init_policy="rule")
    env = JointActionEnv(make_env("human_interference", None, cfg))
    obs, acts, rets, crashed, lengths = demonstrations(env, 3, 0.99)
    assert crashed == 0 and len(lengths) == 3
    model = _baseline_model(algo, env, cfg, 0)
    before = clone_into(model, obs, acts, rets, epochs=0, lengths=lengths)
    after = clone_into(model, obs, acts, rets, epochs=120, lengths=lengths)
    assert after["accuracy"] > 0.8 > before["accuracy"] and after["value_rmse"] < 0.5 * before["value_rmse"]
    if algo == "dqn":
        q, q_target = model.policy.q_net, model.policy.q_net_target
        assert all(th.equal(a, b) for a, b in zip(q.state_dict().values(), q_target.state_dict().values()))
        assert model.exploration_schedule(1.0) == pytest.approx(0.05)  # progress 1.0: the first step
        assert np.mean(model.predict(obs, deterministic=True)[0] == acts) == pytest.approx(after["accuracy"], abs=1e-4)
    else:
        with pytest.raises(ValueError, match="episode lengths"):
            clone_into(model, obs, acts, rets, epochs=1, lengths=lengths[:-1])


def test_baseline_obs_lanes_is_what_the_baseline_learns_on_and_what_its_evaluation_builds(tmp_path):
    """``baseline_obs: lanes``: the joint-action baseline's input is every CAV's per-lane view
    (``world.observation.lane_features``); the checkpoint remembers it, so an evaluation builds the same."""
    from agents.policies import make_model_policy
    from world.actions import decode_joint
    from world.observation import LANE_FEATURES, lane_features

    with pytest.raises(ConfigError, match="baseline_obs"):
        load_train_config(baseline_obs="pixels")
    cfg = load_train_config(**TINY, baseline_obs="lanes", norm_obs=True)
    model = load_model(train("ppo", "human_interference", 0, 64, tmp_path / "l", cfg) / "final.zip", "ppo")
    assert model.baseline_obs == "lanes" and model.observation_space.shape == (3 * LANE_FEATURES,)
    world = PlatoonEnv(scenario="human_interference")
    world.reset(seed=2)
    load_model(tmp_path / "l" / "final.zip", "ppo", env=world)  # its size checked against the lane view
    with pytest.raises(ConfigError, match="baseline_obs lanes"):
        load_model(tmp_path / "l" / "final.zip", "ppo", env=PlatoonEnv(scenario="human_interference", n_cavs=4))
    policy = make_model_policy("ppo", model)
    z = policy.normalize(lane_features(world.observation(), world.cfg.lanes).reshape(1, -1))
    assert list(policy.act(world)) == list(decode_joint(int(model.predict(z, deterministic=True)[0][0]), 3))

