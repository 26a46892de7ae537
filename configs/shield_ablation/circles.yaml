# Ablation (docs/twin.md): configs/shield.yaml with one element switched off.
contact: circles
