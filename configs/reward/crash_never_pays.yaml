# TriCoD's training reward: the paper's terms and weights with two changes, so that no crash pays
# (RewardWeights.crash_margin > 0; `bench train` refuses a reward where it is not, unless the
# file is the paper's).
# 1. The errors of r_H and r_S are capped (20 m of gap error, 5 m/s of speed spread): every
#    crash-free step is then worth at least -0.71 (3 lanes, |a| <= 8 m/s^2), so with gamma 0.8
#    any crash-free future is worth at least -3.55.
# 2. w_C = 20: one crashed CAV of three costs 6.67, more than the best step (0.73) plus the
#    worst future (3.55).  Holds for platoons of up to 4 CAVs (margin 2.38 for 3, 0.72 for 4).
collision: 20.0
lane: -0.1
speed: 0.4
accel: 0.1
lanes_used: 0.2
headway: 0.02
speed_sync: 0.05
v_min: 20.0
v_max: 30.0
a_max: 5.0
target_gap: 8.0
gap_error_cap: 20.0
speed_error_cap: 5.0
