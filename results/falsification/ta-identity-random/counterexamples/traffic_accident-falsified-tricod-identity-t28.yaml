name: traffic_accident-falsified-tricod-identity-t28
trained_on: traffic_accident
description: 'bench falsify counterexample: collision at 5.5 s (not at fault; member
  0 with an HDV: HDV braked beyond the assumed maximum) (robustness -1.000)'
falsified:
  scenario: traffic_accident
  variant: block_left_two
  seed: 4100151
  policy: tricod
  projection: identity
  params:
    disturbances.accident.ahead_m: 272.2012540298438
    disturbances.accident.spread_m: 0.8759100344527715
    hdv_speed.low: 20.60166607744786
    platoon_speed: 18.385944704953463
    density: 17.520786346682677
  trial: 28
  found: null
  checkpoint: agents/trained/tricod_traffic_accident.zip
  checkpoint_sha256: 60ac1eda22eba327b8ae3631face27d50fe540205f3da271e30eee657cd2c5c5
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: false
  replay: bench run --scenario FILE --seed 4100151 --policy tricod --projection identity
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 18.385944704953463
  leader_x: 300.0
  density: 17.520786346682677
  spawn_behind: 200.0
  spawn_ahead: 400.0
  duration: 30.0
  frequency: 15
  speed_limit: 33.3
  d_vision: 200.0
  obs_vehicles: 10
  hdv_speed:
    kind: uniform
    low: 20.60166607744786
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
      ahead_m: 272.2012540298438
      jitter_m: 40.0
      lanes:
      - 0
      - 1
      vehicles: 5
      spread_m: 0.8759100344527715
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
