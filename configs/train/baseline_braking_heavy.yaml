# The braking-start baseline recipe (baseline_braking.yaml) with a crash four times as costly
# (configs/reward/crash_heavy_g099.yaml: w_C 1000) and ten validation episodes per evaluation, so
# that best.zip (the evaluation with the fewest collisions, then the highest reward) is chosen on
# more than three episodes.  docs/learning.md, "Why the DRL baselines do not learn to survive".
gamma: 0.99
reward: crash_heavy_g099
init_policy: braking
eval_episodes: 10
