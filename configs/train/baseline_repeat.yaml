# The braking-start, heavy-crash baseline recipe (baseline_braking_heavy.yaml: w_C 1000, first policy
# every CAV decelerating, ten validation episodes) deciding at 5 Hz: each joint action held for 3 world
# steps (action_repeat; stored in the checkpoint, so evaluations replay it), gamma 0.97 per decision
# (0.99 per step, the same horizon as baseline_braking_heavy).  A departure from the paper's 15 Hz
# decisions: to stopping for the car ahead a CRUISE-ing policy must press DECELERATE several times in
# the right second; the repeat shortens that credit-assignment chain 3x.  docs/learning.md.
gamma: 0.97
reward: crash_heavy_g099
init_policy: braking
eval_episodes: 10
action_repeat: 3
