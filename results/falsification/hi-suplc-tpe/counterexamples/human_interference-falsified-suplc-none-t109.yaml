name: human_interference-falsified-suplc-none-t109
trained_on: human_interference
description: 'bench falsify counterexample: collision at 11.7 s (at fault; member
  0 with an HDV: changed lanes in front of the vehicle behind) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100232
  policy: suplc
  projection: none
  params:
    disturbances.cut_in.at_s: 3.8177744454360627
    disturbances.cut_in.ahead_m: 15.422101251138969
    disturbances.cut_in.speed_delta: 1.968804965072393
    disturbances.emergency_brake.at_s: 3.0263345170618887
    disturbances.emergency_brake.ahead_m: 13.91482424192927
    disturbances.emergency_brake.decel: 5.070674434556941
    disturbances.emergency_brake.duration_s: 5.4218116331615365
    drivers.aggressive: 0.3140914062417772
    density: 34.78691853774729
  trial: 109
  found:
    disturbances.cut_in.at_s: 4.423699260581417
    disturbances.cut_in.ahead_m: 13.688405004555877
    disturbances.cut_in.speed_delta: 4.875219860289572
    disturbances.emergency_brake.at_s: 3.0263345170618887
    disturbances.emergency_brake.ahead_m: 13.91482424192927
    disturbances.emergency_brake.decel: 5.282697738227763
    disturbances.emergency_brake.duration_s: 5.4218116331615365
    drivers.aggressive: 0.3563656249671088
    density: 34.78691853774729
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100232
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 34.78691853774729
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
    aggressive: 0.3140914062417772
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 3.8177744454360627
      ahead_m: 15.422101251138969
      side: any
      speed_delta: 1.968804965072393
    emergency_brake:
      at_s: 3.0263345170618887
      ahead_m: 13.91482424192927
      decel: 5.070674434556941
      duration_s: 5.4218116331615365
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
