name: human_interference
description: >
  Unpredictable HDVs of three driver styles (aggressive / neutral / conservative, each
  drawn from its own IDM/MOBIL parameter ranges) and rule-based disturbances: an
  aggressive driver cutting in front of the platoon, an HDV ahead braking hard.
base:
  density: medium
  duration: 30
  drivers: {aggressive: 0.3, neutral: 0.4, conservative: 0.3}
  hdv_speed: {kind: uniform, low: 21, high: 26}
variants:
  cut_in_left:
    disturbances: {cut_in: {at_s: 2.0, ahead_m: 14, side: left}}
  cut_in_right:
    disturbances: {cut_in: {at_s: 3.0, ahead_m: 12, side: right}}
  emergency_brake:
    disturbances: {emergency_brake: {at_s: 4.0, ahead_m: 30, decel: 6.0, duration_s: 2.5}}
  cut_in_then_brake:
    disturbances:
      cut_in: {at_s: 2.0, ahead_m: 16, side: any}
      emergency_brake: {at_s: 8.0, ahead_m: 45, decel: 5.0, duration_s: 3.0}
  aggressive_crowd:
    drivers: {aggressive: 0.7, neutral: 0.2, conservative: 0.1}
search:  # bench falsify: the scene it searches around and the ranges (inside the shield's contract)
  variant: cut_in_then_brake
  parameters:
    disturbances.cut_in.at_s: [1.0, 10.0]
    disturbances.cut_in.ahead_m: [4.0, 30.0]
    disturbances.cut_in.speed_delta: [-4.0, 5.0]
    disturbances.emergency_brake.at_s: [3.0, 20.0]
    disturbances.emergency_brake.ahead_m: [10.0, 80.0]
    disturbances.emergency_brake.decel: [2.0, 6.0]
    disturbances.emergency_brake.duration_s: [0.5, 6.0]
    drivers.aggressive: [0.0, 1.0]
    density: [10.0, 40.0]
  outside_contract:  # only with bench falsify --outside-contract; findings reported apart
    disturbances.emergency_brake.decel: [2.0, 9.0]  # beyond hdv_brake_max (6.0, configs/shield.yaml)
