# PPO with a history of observations (issue 14: infer the wind from the drift), "train"
# randomisation; otherwise ppo.yaml.  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo.yaml
training:
  # the last 4 observations (0.8 s at 5 Hz) side by side: drift and attitude trends
  frame_stack: 4
  total_timesteps: 3000000
