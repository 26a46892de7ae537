# Every kind of network fault on the agents' proposals and the observations.
seed: 11
rules:
  - {key: "agent/*/proposal", drop: 0.05, duplicate: 0.05, reorder: 0.05, corrupt: 0.02}
  - {key: "world/obs/*", drop: 0.05, duplicate: 0.05, corrupt: 0.02}
