# The DRL baselines' recipe (docs/learning.md, "Why the DRL baselines do not learn to survive"): the paper's
# table, with gamma 0.99 (the paper: 0.8, under which crashing later beats surviving) and the reward whose
# crash margin holds at 0.99, started from the braking policy (every CAV: decelerate 0.8, cruise 0.13,
# accelerate 0.03, a lane change 0.02 each) instead of uniform over the 125 joint actions.
learning_rate: 5.0e-4   # eta
n_steps: 256            # steps for each environment per update
total_steps: 100000     # N_t
beta1: 1.0              # value-loss weight
beta2: 0.01             # entropy weight
batch_size: 128         # minibatch size
gamma: 0.99             # discount factor (the paper: 0.8)
# ours (not in the paper's table)
gae_lambda: 0.95
target_kl: 0.01
net_arch: [128, 128]
n_envs: 2
eval_every: 10000
eval_episodes: 3
checkpoint_every: 10000
mask: true
mask_horizon: 15
duration: 20.0
reward: crash_never_pays_g099
init_policy: braking
