# ppo_flight_mission_gain.yaml on flight_law: the gain starts from the law with the most
# successes within 100 m and can cut its thrust (a gain of 0: flight_law_mission's coast) where
# the hand-over's swing or the divert asks for it.  On 1000 validation episodes the better of
# flight_law and flight_law_mission's coasts (4 to 15 s) per episode completes 88.0 % of the
# missions at 46.7 % within 100 m, each law alone 76.4 % / 47.2 % and 82.4 % / 43.2 % (coasting
# from 6 s; from 12 s, as it ships: 83.8 % / 39.8 %).
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_gain.yaml
training:
  residual: flight_law
  residual_parameters: {}  # flight_law's own defaults
