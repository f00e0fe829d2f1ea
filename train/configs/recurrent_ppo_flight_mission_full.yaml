# recurrent_ppo_flight_mission.yaml with a full-authority residual (training.residual_bound
# 1.0): the LSTM's memory and the authority to cancel flight_law's command together (the two
# levers of recurrent_ppo_flight_mission.yaml and ppo_flight_mission_full.yaml).
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: recurrent_ppo_flight_mission.yaml
training:
  residual_bound: 1.0
