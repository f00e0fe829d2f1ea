# ppo_flight_mission_coast.yaml (the full-authority residual on flight_law_mission) with a
# discount that sees the hand-over from the first decision: at 10 Hz a descent is ~630
# decisions, and gamma 0.995 weighs the terminal mission reward at 0.995^630 = 0.04 from the
# start (a horizon 1/(1 - gamma) of 20 s), gamma 0.999 at 0.53 (100 s, longer than a descent).
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_coast.yaml
algorithm:
  gamma: 0.999
