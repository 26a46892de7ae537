name: human_interference-falsified-suplc-none-t142
trained_on: human_interference
description: 'bench falsify counterexample: collision at 25.4 s (at fault; member
  1 with a platoon mate: platoon mate) (robustness -1.000)'
falsified:
  scenario: human_interference
  variant: cut_in_then_brake
  seed: 4100265
  policy: suplc
  projection: none
  params:
    disturbances.cut_in.at_s: 2.583524267786892
    disturbances.cut_in.ahead_m: 15.28768889214698
    disturbances.cut_in.speed_delta: 1.8621717471538999
    disturbances.emergency_brake.at_s: 7.935931219359759
    disturbances.emergency_brake.ahead_m: 14.26434540881452
    disturbances.emergency_brake.decel: 4.923225314407854
    disturbances.emergency_brake.duration_s: 4.612026630855215
    drivers.aggressive: 0.4029830042175011
    density: 36.24392367864367
  trial: 142
  found:
    disturbances.cut_in.at_s: 4.334097071147569
    disturbances.cut_in.ahead_m: 13.150755568587918
    disturbances.cut_in.speed_delta: 4.4486869886155995
    disturbances.emergency_brake.at_s: 7.7437248774390355
    disturbances.emergency_brake.ahead_m: 14.26434540881452
    disturbances.emergency_brake.decel: 4.692901257631416
    disturbances.emergency_brake.duration_s: 5.149368841140286
    drivers.aggressive: 0.5059660084350022
    density: 36.24392367864367
  checkpoint: null
  checkpoint_sha256: null
  shield_sha256: d75d1538717e8054d92c4df7c6a25ca9eb47c6a90c851f14740cd598784cf0d8
  at_fault: true
  replay: bench eval --scenarios FILE --policies suplc --seeds 4100265
base:
  lanes: 3
  n_cavs: 3
  platoon_lane: 1
  platoon_gap: 8.0
  platoon_speed: 25.0
  leader_x: 300.0
  density: 36.24392367864367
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
    aggressive: 0.4029830042175011
    neutral: 0.4
    conservative: 0.3
  disturbances:
    cut_in:
      at_s: 2.583524267786892
      ahead_m: 15.28768889214698
      side: any
      speed_delta: 1.8621717471538999
    emergency_brake:
      at_s: 7.935931219359759
      ahead_m: 14.26434540881452
      decel: 4.923225314407854
      duration_s: 4.612026630855215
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
