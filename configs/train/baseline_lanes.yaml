# The rule-start baseline (baseline_rule.yaml: the rule planner cloned first, w_C 1000, gamma 0.99,
# standardised observations, ten validation episodes) on the per-lane view of the scene (baseline_obs:
# lanes, world.observation.lane_features: for each CAV the nearest body ahead and behind in its lane and
# the two beside, gap and closing speed) instead of the flattened kinematics rows, from which the clone
# does not generalise.  A departure from the paper's observation; docs/learning.md.
gamma: 0.99
reward: crash_heavy_g099
init_policy: rule
clone_episodes: 30
eval_episodes: 10
norm_obs: true
baseline_obs: lanes
