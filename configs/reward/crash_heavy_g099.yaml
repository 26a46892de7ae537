# crash_never_pays_g099 with w_C = 1000: a crashed CAV of three costs 333, four times the margin that
# gamma 0.99 needs; for the braking-start baseline experiment of docs/learning.md (braking PPO at w_C 250
# drifted back to 25 m/s: the speed it gains outweighed the crash it risked).
collision: 1000.0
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
