# The twin-world shield's assumptions and requirements (world/shield.py, docs/twin.md).
# Margin rule: RSS safe longitudinal distance (Shalev-Shwartz et al. 2017, Def. 1), evaluated
# exactly for the two braking profiles, at every step of the twin's horizon.
d_min: 2.0            # [m] bumper gap left when follower and leader have both stopped
response_hdv: 0.2     # [s] CAV response to an HDV ahead: one 15 Hz tick to see it, one to act, + margin
response_mate: 0.0667 # [s] to a platoon mate: the coordinator decides both in the same tick (1/15 s)
hdv_brake_max: 6.0    # [m/s^2] most an HDV brakes: highway-env IDMVehicle.ACC_MAX clips every
                      # HDV command to +-6; scripted emergency brakes are validated against it
cav_brake_max: 8.0    # [m/s^2] a CAV's emergency brake (PlatoonVehicle.BRAKE_MAX)
rear_brake: 6.0       # [m/s^2] a CAV changing lanes keeps a gap from which the vehicle behind in the
rear_response: 0.2    # [s]     target lane can stop if the CAV brakes at rear_brake (no reckless cut-in)
lane_change_done: 0.5 # [m] a lane change counts as finished within this of the target lane's centre
s1_check_steps: 1     # [steps] margin look-ahead of the S1 (LQR) joint command: the LQR re-decides every tick,
                      # so its margin is judged over one (RSS: at or above the margin after the tick, the
                      # emergency brake is still available at the next); 15 (held) vetoes S1 in routine
                      # traffic.  Contact is judged over the projection's horizon, the command held.
