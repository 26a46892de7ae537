name: hil_leader_breakdown
description: >
  The paper's second hardware-in-the-loop case: the platoon leader breaks down and
  decelerates at 5 m/s^2 to a stop; the followers change lanes in a staggered way,
  then the platoon reforms.
base:
  density: simple
  duration: 40
  platoon_lane: 1
  hdv_speed: {kind: uniform, low: 21, high: 25}
variants:
  breakdown_early:
    disturbances: {leader_breakdown: {at_s: 3.0, decel: 5.0}}
  breakdown_late:
    disturbances: {leader_breakdown: {at_s: 6.0, decel: 5.0}}
