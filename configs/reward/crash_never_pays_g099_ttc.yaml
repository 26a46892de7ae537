# crash_never_pays_g099 with a time-to-collision term (not in the paper) and w_C 400, the crash margin at
# gamma 0.99 with it (11.6): every member loses w_T (1 - TTC / 3 s) per step while it closes on the vehicle
# ahead in its lane within 3 s, a warning before the crash for the DRL baselines (docs/learning.md).
collision: 400.0
ttc: 0.5
ttc_horizon: 3.0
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
