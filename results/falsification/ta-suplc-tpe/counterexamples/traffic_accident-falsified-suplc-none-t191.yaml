name: traffic_accident-falsified-suplc-none-t191
trained_on: traffic_accident
description: 'bench falsify counterexample: collision at 8.4 s (at fault; member 0
  with a platoon mate: platoon mate) (robustness -1.000)'
falsified:
  scenario: traffic_accident
  variant: block_left_two
  seed: 4100314
  policy: suplc
  projection: none
  params:
    disturbances.accident.ahead_m: 253.78495492643674
    disturbances.accident.spread_m: 38.0129221820492
    hdv_speed.low: 18.56768129190741
    platoon_speed: 28.792337147392082
    density: 17.844285003407926
  trial: 191
  found: null
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100314
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 28.792337147392082
  leader_x: 300.0
  density: 17.844285003407926
  spawn_behind: 200.0
  spawn_ahead: 400.0
  duration: 30.0
  frequency: 15
  speed_limit: 33.3
  d_vision: 200.0
  obs_vehicles: 10
  hdv_speed:
    kind: uniform
    low: 18.56768129190741
    high: 26.0
    modes:
    - 14.0
    - 28.0
    std: 1.5
    weight: 0.5
  shuffle_speeds: false
  drivers:
    aggressive: 0.2
    neutral: 0.6
    conservative: 0.2
  disturbances:
    cut_in: null
    emergency_brake: null
    stalled: null
    accident:
      ahead_m: 253.78495492643674
      jitter_m: 40.0
      lanes:
      - 0
      - 1
      vehicles: 5
      spread_m: 38.0129221820492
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
