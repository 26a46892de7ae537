name: human_interference-falsified-ppo-none-t186
trained_on: human_interference
description: 'bench falsify counterexample: collision at 7.9 s (at fault; member 0
  with an HDV: ran into a vehicle ahead) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100309
  policy: ppo
  projection: none
  params:
    disturbances.cut_in.at_s: 4.99072671683121
    disturbances.cut_in.ahead_m: 25.83897278314827
    disturbances.cut_in.speed_delta: 4.5540444959561315
    disturbances.emergency_brake.at_s: 3.6516655748814344
    disturbances.emergency_brake.ahead_m: 22.284023220711944
    disturbances.emergency_brake.decel: 4.78411226293228
    disturbances.emergency_brake.duration_s: 5.748235983673423
    drivers.aggressive: 0.3395645886733674
    density: 27.022750759835056
  trial: 186
  found: null
  checkpoint: agents/trained/ppo_human_interference.zip
  checkpoint_sha256: de5c66de7f8de7872f09d6d0a8bd3fc01abe08e889f98934b746b363d0b380a5
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies ppo --seeds 4100309
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 27.022750759835056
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
    aggressive: 0.3395645886733674
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 4.99072671683121
      ahead_m: 25.83897278314827
      side: any
      speed_delta: 4.5540444959561315
    emergency_brake:
      at_s: 3.6516655748814344
      ahead_m: 22.284023220711944
      decel: 4.78411226293228
      duration_s: 5.748235983673423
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
