name: human_interference-falsified-suplc-none-t82
trained_on: human_interference
description: 'bench falsify counterexample: collision at 15.9 s (at fault; member
  0 with an HDV: changed lanes in front of the vehicle behind) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100205
  policy: suplc
  projection: none
  params:
    disturbances.cut_in.at_s: 2.561295267059872
    disturbances.cut_in.ahead_m: 13.322265489211333
    disturbances.cut_in.speed_delta: 1.868262707051901
    disturbances.emergency_brake.at_s: 6.751708310557055
    disturbances.emergency_brake.ahead_m: 23.8128286244131
    disturbances.emergency_brake.decel: 4.94615043361008
    disturbances.emergency_brake.duration_s: 5.953899909029032
    drivers.aggressive: 0.33687735449365785
    density: 33.31407806330414
  trial: 82
  found:
    disturbances.cut_in.at_s: 4.2451810682394875
    disturbances.cut_in.ahead_m: 13.322265489211333
    disturbances.cut_in.speed_delta: 4.473050828207604
    disturbances.emergency_brake.at_s: 3.006833242228219
    disturbances.emergency_brake.ahead_m: 16.750438165884134
    disturbances.emergency_brake.decel: 4.784601734440319
    disturbances.emergency_brake.duration_s: 5.953899909029032
    drivers.aggressive: 0.4475094179746315
    density: 33.31407806330414
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100205
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 33.31407806330414
  spawn_behind: 200.0
  spawn_ahead: 400.0
  duration: 30.0
  frequency: 15
  speed_limit: 33.3
  d_vision: 200.0
  obs_vehicles: 10
  hdv_speed:
    kind: uniform
    low: 21.0
    high: 26.0
    modes:
    - 14.0
    - 28.0
    std: 1.5
    weight: 0.5
  shuffle_speeds: false
  drivers:
    aggressive: 0.33687735449365785
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 2.561295267059872
      ahead_m: 13.322265489211333
      side: any
      speed_delta: 1.868262707051901
    emergency_brake:
      at_s: 6.751708310557055
      ahead_m: 23.8128286244131
      decel: 4.94615043361008
      duration_s: 5.953899909029032
    stalled: null
    accident: null
    leader_breakdown: null
    stop_and_go: null
  levelk: null
  reward:
    collision: 5.0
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
    gap_error_cap: null
    speed_error_cap: null
    ttc: 0.0
    ttc_horizon: 3.0
  outside_contract: false
variants:
  falsified: {}
