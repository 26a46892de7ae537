name: hil_static_obstruction
description: >
  The paper's first hardware-in-the-loop case: a multi-vehicle collision blocks several
  lanes ahead; the leader changes lane first, the followers when safe, and the platoon
  reforms behind the obstruction.
base:
  density: simple
  duration: 40
  platoon_lane: 1
  hdv_speed: {kind: uniform, low: 21, high: 25}
variants:
  block_center_and_left:
    disturbances: {accident: {ahead_m: 200, lanes: [0, 1], vehicles: 6, spread_m: 25}}
  block_center_and_right:
    disturbances: {accident: {ahead_m: 200, lanes: [1, 2], vehicles: 6, spread_m: 25}}
