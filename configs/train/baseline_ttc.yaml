# The braking-start baseline recipe (baseline_braking.yaml: gamma 0.99, first policy every CAV
# decelerating) under the reward with a time-to-collision warning (crash_never_pays_g099_ttc.yaml),
# ten validation episodes per evaluation.  docs/learning.md, "Why the DRL baselines do not learn to survive".
gamma: 0.99
reward: crash_never_pays_g099_ttc
init_policy: braking
eval_episodes: 10
