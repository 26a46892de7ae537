name: human_interference-falsified-suplc-none-t129
trained_on: human_interference
description: 'bench falsify counterexample: collision at 14.6 s (at fault; member
  0 with an HDV: changed lanes in front of the vehicle behind) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100252
  policy: suplc
  projection: none
  params:
    disturbances.cut_in.at_s: 4.897750722443466
    disturbances.cut_in.ahead_m: 14.887961243836541
    disturbances.cut_in.speed_delta: 1.856729487318661
    disturbances.emergency_brake.at_s: 7.42004281243344
    disturbances.emergency_brake.ahead_m: 30.647521294131188
    disturbances.emergency_brake.decel: 4.996694998717986
    disturbances.emergency_brake.duration_s: 4.950172849264122
    drivers.aggressive: 0.32942470088187514
    density: 34.692233252151624
  trial: 129
  found:
    disturbances.cut_in.at_s: 4.897750722443466
    disturbances.cut_in.ahead_m: 11.551844975346162
    disturbances.cut_in.speed_delta: 4.426917949274644
    disturbances.emergency_brake.at_s: 5.680171249733761
    disturbances.emergency_brake.ahead_m: 16.295042588262373
    disturbances.emergency_brake.decel: 4.986779994871945
    disturbances.emergency_brake.duration_s: 5.600230465685497
    drivers.aggressive: 0.4176988035275005
    density: 34.692233252151624
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100252
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 34.692233252151624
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
    aggressive: 0.32942470088187514
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 4.897750722443466
      ahead_m: 14.887961243836541
      side: any
      speed_delta: 1.856729487318661
    emergency_brake:
      at_s: 7.42004281243344
      ahead_m: 30.647521294131188
      decel: 4.996694998717986
      duration_s: 4.950172849264122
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
