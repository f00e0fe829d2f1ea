# ppo_flight_mission_full.yaml on flight_law_mission (training.residual): the full-authority
# residual starts from the classical law with the most missions (it coasts before every
# hand-over the lander's divert can take) and may add thrust back where the swing allows it.
# The law as these runs fly it: coasting from 6 s to go after a 10 s taper (flight_law's window;
# flight_law_mission's own coasts from 12 s after 5 s).
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_full.yaml
training:
  residual: flight_law_mission
  residual_parameters: {coast_s: 6.0, taper_s: 10.0}
