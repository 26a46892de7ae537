# The braking-start, heavy-crash baseline recipe (baseline_braking_heavy.yaml: gamma 0.99, w_C 1000, first
# policy every CAV decelerating, ten validation episodes) with standardised observations (norm_obs:
# VecNormalize's running mean and std, saved in the checkpoint).  highway-env's ranges put a follower's 8 m
# gap at 0.04 of the observation's scale and 1 m/s of closing speed at 0.0125.  docs/learning.md.
gamma: 0.99
reward: crash_heavy_g099
init_policy: braking
eval_episodes: 10
norm_obs: true
