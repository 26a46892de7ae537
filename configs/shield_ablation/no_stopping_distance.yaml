# Ablation (docs/twin.md): configs/shield.yaml with one element switched off.
stopping_distance: false
