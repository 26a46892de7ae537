name: flow_oscillation
description: >
  Congestion-driven instability: bimodal initial speeds, random vehicle ordering and
  HDVs ahead whose desired speed alternates, generating stop-and-go waves.
base:
  density: medium
  duration: 30
  shuffle_speeds: true
  hdv_speed: {kind: bimodal, modes: [14, 27], std: 1.5, weight: 0.5}
  disturbances:
    stop_and_go: {wave_makers: 3, period_s: 12, low_speed: 8, high_speed: 26}
variants:
  waves_short:
    disturbances: {stop_and_go: {wave_makers: 4, period_s: 8, low_speed: 10, high_speed: 25}}
  waves_long:
    disturbances: {stop_and_go: {wave_makers: 3, period_s: 16, low_speed: 6, high_speed: 27}}
  slow_majority:
    hdv_speed: {kind: bimodal, modes: [12, 26], std: 2.0, weight: 0.7}
search:  # bench falsify: the scene it searches around and the ranges (inside the shield's contract)
  variant: waves_short
  parameters:
    disturbances.stop_and_go.period_s: [4.0, 20.0]
    disturbances.stop_and_go.low_speed: [0.0, 15.0]
    disturbances.stop_and_go.high_speed: [20.0, 30.0]
    hdv_speed.std: [0.5, 4.0]
    density: [10.0, 40.0]
