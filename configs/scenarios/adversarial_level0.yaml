name: adversarial_level0
description: >
  The paired control of adversarial_levelk: the same scenes seed for seed (same variants,
  same vehicles, speeds and driver styles), every HDV at level 0 (IDM/MOBIL).  The
  difference between the two is what the Level-K drivers do.
trained_on: human_interference
base:
  density: medium
  duration: 30
  drivers: {aggressive: 0.3, neutral: 0.4, conservative: 0.3}
  hdv_speed: {kind: uniform, low: 21, high: 27}
  levelk: {level1: 0.0, level2: 0.0, near_m: 150}
variants:
  level1_near: {}
  level2_near: {}
  mixed: {}
  mixed_dense:
    density: hard
