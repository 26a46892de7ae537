# crash_never_pays with w_C = 250: the crash margin holds at gamma 0.99 (3 CAVs: one crashed CAV costs
# 83, more than the best step plus the worst crash-free future, 0.73 + 0.71 / 0.01).  For the baselines'
# gamma experiment of docs/learning.md (configs/train/gamma099.yaml).
collision: 250.0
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
