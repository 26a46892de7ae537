# The paper's reward weights (Section "Reward for Platooning"), as printed: the bench's evaluation
# reward (every `bench eval` table's reward column) and a training reward for comparison.
# A crash can pay with these weights: r_H and r_S are uncapped, so a split platoon's steps are
# worth ever less, and ending the episode by a crash (w_C / n = -1.67 for one of three CAVs) can
# beat going on.  `bench train --reward paper` says so when it starts.
collision: 5.0     # w_C
lane: -0.1         # w_L (r_L as printed is -1 at the lane centre: a negative weight rewards it)
speed: 0.4         # w_F
accel: 0.1         # w_A
lanes_used: 0.2    # w_M
headway: 0.02      # w_H
speed_sync: 0.05   # w_S
v_min: 20.0
v_max: 30.0
a_max: 5.0
target_gap: 8.0
