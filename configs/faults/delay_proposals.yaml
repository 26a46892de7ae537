# Proposals arrive 20 ms late (and some are duplicated).
seed: 5
rules:
  - {key: "agent/*/proposal", delay_ms: 20, duplicate: 0.1}
