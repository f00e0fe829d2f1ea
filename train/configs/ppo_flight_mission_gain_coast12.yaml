# ppo_flight_mission_gain.yaml on flight_law_mission as it ships: its window tapering from 17 s
# to go to a coast at 12 s (coast_s 12, taper_s 5), the mission's best fixed coast on validation
# episodes, where ppo_flight_mission_gain.yaml's law coasts from 6 s.  The gain (0 to 2) may
# cut the law's thrust sooner or give it back later, episode by episode.
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_gain.yaml
training:
  residual_parameters: {}  # flight_law_mission's own defaults
