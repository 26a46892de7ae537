# Ablation (docs/twin.md): configs/shield.yaml with one element switched off.
lane_change_discipline: false
