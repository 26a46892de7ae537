# 10 % of the local observations and of the world states are lost.
seed: 7
rules:
  - {key: "world/obs/*", drop: 0.1}
  - {key: "world/state", drop: 0.1}
