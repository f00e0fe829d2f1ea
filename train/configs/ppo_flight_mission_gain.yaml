# ppo_flight_mission_horizon.yaml with the agent's action a gain on flight_law_mission's command
# (training.residual_mode scale: the env flies (1 + a) x the law's, a gain from 0 to 2) instead
# of a thrust added to it.  The law's fixed coast leaves missions on the table: on 1000
# validation episodes each of coast_s 4 to 15 s completes 78.5 to 83.2 %, the best of them per
# episode 87.4 %; a gain of 0 is a coast at once, where an added thrust must cancel a command the
# agent does not see (the law's filter state).  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_horizon.yaml
training:
  residual_mode: scale
