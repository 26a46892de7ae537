# Ablation (docs/twin.md): configs/shield.yaml with one element switched off.
emergency_brake: false
