# ppo_flight_mission.yaml with a full-authority residual (training.residual_bound 1.0): the agent
# can cancel flight_law's command, e.g. stop thrusting late to leave the payload a calmer
# hand-over (flight_law's unsafe separations), which a correction bounded at 0.25 T_max cannot.
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission.yaml
training:
  residual_bound: 1.0
