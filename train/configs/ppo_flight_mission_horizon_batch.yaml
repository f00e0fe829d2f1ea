# ppo_flight_mission_horizon.yaml with four times the rollout per update: 2048 steps x 16 envs =
# 32768 decisions, about 52 descents of ~630 (512 steps held 13), so that each update sees
# enough terminal mission outcomes (a 0/1 success, mostly set by the winds) for its advantage to
# rise above their noise; twice the steps (2M: 61 updates). Numbers as YAML floats (3.0e-4).
base: ppo_flight_mission_horizon.yaml
training:
  total_timesteps: 2000000
algorithm:
  n_steps: 2048
