# Experiment (docs/formation.md): the S1 (LQR) command judged over one tick.
s1_check_steps: 1
