# ppo_flight_mission_gain.yaml with the exploration noise 0.37 (log_std_init -1.0) instead of
# 0.14: around a gain of 1 the noise of 0.14 never comes near a coast (a gain of 0 is 7 of its
# standard deviations away), though a fixed coast of 12 s instead of flight_law_mission's 6 s
# completes 1.2 [0.6, 1.9] points more missions on 6000 validation episodes (seed 12,000,000).
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_gain.yaml
algorithm:
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.0
