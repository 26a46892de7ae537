name: traffic_accident
description: >
  Stalled vehicles ahead of the platoon at random positions and lanes, and a
  multi-vehicle collision blocking two lanes: the platoon must reconfigure, brake or
  dissolve and pass.
base:
  density: medium
  duration: 30
  hdv_speed: {kind: uniform, low: 21, high: 26}
variants:
  block_left_two:
    disturbances: {accident: {ahead_m: 250, jitter_m: 40, lanes: [0, 1], vehicles: 5, spread_m: 30}}
  block_right_two:
    disturbances: {accident: {ahead_m: 250, jitter_m: 40, lanes: [1, 2], vehicles: 5, spread_m: 30}}
  stalled_random:
    disturbances: {stalled: {count: 3, ahead_m: [150, 400]}}
  stalled_in_lane:
    disturbances: {stalled: {count: 1, ahead_m: [180, 300], lanes: [1]}}
search:  # bench falsify: the scene it searches around and the ranges (inside the shield's contract)
  variant: block_left_two
  parameters:
    disturbances.accident.ahead_m: [80.0, 400.0]
    disturbances.accident.spread_m: [0.0, 60.0]
    hdv_speed.low: [15.0, 25.0]
    platoon_speed: [18.0, 30.0]
    density: [10.0, 40.0]
