# Ablation (docs/twin.md): every element off - the paper's 2 m bumper-gap margin with no brake, circles,
# no lane-change discipline (today's world and option order).
stopping_distance: false
emergency_brake: false
contact: circles
lane_change_discipline: false
