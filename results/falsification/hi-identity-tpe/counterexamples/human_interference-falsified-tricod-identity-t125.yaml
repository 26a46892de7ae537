name: human_interference-falsified-tricod-identity-t125
trained_on: human_interference
description: 'bench falsify counterexample: collision at 11.5 s (at fault; member
  0 with a platoon mate: platoon mate) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100248
  policy: tricod
  projection: identity
  params:
    disturbances.cut_in.at_s: 2.821332727070636
    disturbances.cut_in.ahead_m: 13.473033394355937
    disturbances.cut_in.speed_delta: 2.031900337090832
    disturbances.emergency_brake.at_s: 7.893206725206234
    disturbances.emergency_brake.ahead_m: 34.99680695980529
    disturbances.emergency_brake.decel: 4.775387677855237
    disturbances.emergency_brake.duration_s: 4.951665960189835
    drivers.aggressive: 0.08263900988496506
    density: 16.323798155155835
  trial: 125
  found: null
  checkpoint: agents/trained/tricod_human_interference.zip
  checkpoint_sha256: 6bbc25ec2b1fa3bed89e47da2d2d055be4c141d1261dbac99bbd770aeef70fae
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench run --scenario FILE --seed 4100248 --policy tricod --projection identity
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 16.323798155155835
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
    aggressive: 0.08263900988496506
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 2.821332727070636
      ahead_m: 13.473033394355937
      side: any
      speed_delta: 2.031900337090832
    emergency_brake:
      at_s: 7.893206725206234
      ahead_m: 34.99680695980529
      decel: 4.775387677855237
      duration_s: 4.951665960189835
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
