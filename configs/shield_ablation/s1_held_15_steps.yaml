# Experiment (docs/formation.md): the S1 (LQR) command held for the whole 15-step horizon, as the
# first shield judged it (the LQR re-decides every tick, so this vetoes S1 in routine traffic).
s1_check_steps: 15
