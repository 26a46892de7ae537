name: human_interference-falsified-suplc-none-t172
trained_on: human_interference
description: 'bench falsify counterexample: collision at 15.0 s (at fault; member
  0 with an HDV: changed lanes in front of the vehicle behind) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100295
  policy: suplc
  projection: none
  params:
    disturbances.cut_in.at_s: 5.149158735560178
    disturbances.cut_in.ahead_m: 13.010117718609354
    disturbances.cut_in.speed_delta: 4.837945801027552
    disturbances.emergency_brake.at_s: 8.078315111491852
    disturbances.emergency_brake.ahead_m: 12.941841930255757
    disturbances.emergency_brake.decel: 4.922014150741407
    disturbances.emergency_brake.duration_s: 5.370994143178884
    drivers.aggressive: 0.5249223724149367
    density: 39.58071638589125
  trial: 172
  found: null
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100295
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 39.58071638589125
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
    aggressive: 0.5249223724149367
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 5.149158735560178
      ahead_m: 13.010117718609354
      side: any
      speed_delta: 4.837945801027552
    emergency_brake:
      at_s: 8.078315111491852
      ahead_m: 12.941841930255757
      decel: 4.922014150741407
      duration_s: 5.370994143178884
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
