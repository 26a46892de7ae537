name: adversarial_levelk
description: >
  Stress test against unscripted, interactive adversarial HDVs (Level-K game theory):
  background HDVs near the platoon are level-1 or level-2 drivers that pick their lane
  and speed by a short look-ahead against level-(k-1) predictions of their neighbours,
  the platoon included, valuing only their own progress and their own safety
  (world/levelk.py).  The other HDVs are IDM/MOBIL (level 0).  No scripted disturbance.
  Policies are not trained here: the shipped ones of human_interference (IDM + MOBIL
  traffic) are used, as in the paper's stress test.
trained_on: human_interference
base:
  density: medium
  duration: 30
  drivers: {aggressive: 0.3, neutral: 0.4, conservative: 0.3}
  hdv_speed: {kind: uniform, low: 21, high: 27}
  levelk: {level1: 0.5, level2: 0.0, near_m: 150}
variants:
  level1_near:
    levelk: {level1: 0.7, level2: 0.0}
  level2_near:
    levelk: {level1: 0.0, level2: 0.7}
  mixed:
    levelk: {level1: 0.35, level2: 0.35}
  mixed_dense:
    density: hard
    levelk: {level1: 0.35, level2: 0.35}
