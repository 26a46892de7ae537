# The braking-start, heavy-crash baseline recipe (baseline_braking_heavy.yaml: gamma 0.99, w_C 1000,
# first policy every CAV decelerating, ten validation episodes) with the rewards scaled by the running
# std of the discounted return (norm_reward: stable-baselines3's VecNormalize), so that the value
# loss of a crash does not swamp the policy's gradient under the shared gradient-norm clip of 0.5.
# docs/learning.md, "Why the DRL baselines do not learn to survive".
gamma: 0.99
reward: crash_heavy_g099
init_policy: braking
eval_episodes: 10
norm_reward: true
