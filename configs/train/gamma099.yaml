# The paper's hyperparameter table (Section "Environment and simulation setting").
learning_rate: 5.0e-4   # eta
n_steps: 256            # steps for each environment per update
total_steps: 100000     # N_t
beta1: 1.0              # value-loss weight
beta2: 0.01             # entropy weight
batch_size: 128         # minibatch size
gamma: 0.99             # discount factor (the paper: 0.8); an experiment for the baselines (docs/learning.md)
# ours (not in the paper's table)
gae_lambda: 0.95
target_kl: 0.01
net_arch: [128, 128]
n_envs: 2               # platoon environments, each in its own worker process (256 steps each per update)
eval_every: 10000
eval_episodes: 3
checkpoint_every: 10000
mask: true
mask_horizon: 15
duration: 20.0
reward: crash_never_pays  # configs/reward/: a crash never pays (paper: the printed weights)
