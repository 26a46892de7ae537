name: human_interference-falsified-tricod-priority-t631
trained_on: human_interference
description: 'bench falsify counterexample: collision at 11.5 s (at fault; member
  0 with an HDV: ran into a vehicle ahead) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100754
  policy: tricod
  projection: priority
  params:
    disturbances.cut_in.at_s: 2.432682807643999
    disturbances.cut_in.ahead_m: 16.3255803657296
    disturbances.cut_in.speed_delta: -2.2530469125710986
    disturbances.emergency_brake.at_s: 8.073080549696737
    disturbances.emergency_brake.ahead_m: 30.24102549342664
    disturbances.emergency_brake.decel: 4.7364210170877765
    disturbances.emergency_brake.duration_s: 3.6795126439737342
    drivers.aggressive: 0.07624255052499157
    density: 34.5222271156544
  trial: 631
  found:
    disturbances.cut_in.at_s: 2.865365615287998
    disturbances.cut_in.ahead_m: 17.302321462918393
    disturbances.cut_in.speed_delta: -2.2530469125710986
    disturbances.emergency_brake.at_s: 8.073080549696737
    disturbances.emergency_brake.ahead_m: 30.24102549342664
    disturbances.emergency_brake.decel: 4.472842034175553
    disturbances.emergency_brake.duration_s: 5.718050575894937
    drivers.aggressive: 0.07624255052499157
    density: 34.5222271156544
  checkpoint: agents/trained/tricod_human_interference.zip
  checkpoint_sha256: 6bbc25ec2b1fa3bed89e47da2d2d055be4c141d1261dbac99bbd770aeef70fae
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench run --scenario FILE --seed 4100754 --policy tricod --projection priority
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 34.5222271156544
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
    aggressive: 0.07624255052499157
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 2.432682807643999
      ahead_m: 16.3255803657296
      side: any
      speed_delta: -2.2530469125710986
    emergency_brake:
      at_s: 8.073080549696737
      ahead_m: 30.24102549342664
      decel: 4.7364210170877765
      duration_s: 3.6795126439737342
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
