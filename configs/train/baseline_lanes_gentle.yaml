# baseline_lanes.yaml (the rule planner cloned first, on the per-lane view) with a clone fitted twice as
# long (60 epochs) and PPO's steps made smaller (learning rate 1e-4 instead of 5e-4, entropy bonus 0.001
# instead of 0.01), so that its first updates do not undo the clone.  docs/learning.md.
gamma: 0.99
reward: crash_heavy_g099
init_policy: rule
clone_episodes: 30
clone_epochs: 60
eval_episodes: 10
norm_obs: true
baseline_obs: lanes
learning_rate: 1.0e-4
beta2: 0.001
