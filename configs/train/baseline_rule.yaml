# A baseline that starts from the rule planner (init_policy: rule, agents/imitation.py: behaviour cloning
# of its joint actions on 30 demonstration episodes, the critic fitted to their returns), then learns
# under a crash four times as costly as gamma 0.99 needs (crash_heavy_g099: w_C 1000), with standardised
# observations (norm_obs, their statistics starting as the demonstrations') and ten validation episodes,
# best.zip = the fewest validation collisions, then the highest reward.  docs/learning.md.
gamma: 0.99
reward: crash_heavy_g099
init_policy: rule
clone_episodes: 30
eval_episodes: 10
norm_obs: true
