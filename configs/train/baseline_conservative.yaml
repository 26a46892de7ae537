# A DRL baseline's recipe (docs/learning.md, "Why the DRL baselines do not learn to survive"): the paper's
# table (every key not here: agents/train_config.py's defaults), with gamma 0.99 (the paper: 0.8, under
# which crashing later beats surviving), the reward whose crash margin holds at 0.99, and a first policy
# in which every CAV draws cruise 0.8, decelerate 0.13, accelerate 0.03, a lane change 0.02 each, instead
# of uniform over the 125 joint actions.
gamma: 0.99
reward: crash_never_pays_g099
init_policy: conservative
