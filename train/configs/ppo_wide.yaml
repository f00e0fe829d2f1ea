# PPO on MarsParachute-v0, "wide" randomisation (its support holds every drawn frozen suite of
# the ideal env: stress and ood fly in distribution); otherwise ppo.yaml.  Numbers as YAML
# floats (3.0e-4, not 3e-4).
base: ppo.yaml
env:
  randomization: wide
training:
  total_timesteps: 1600000
  eval_seed: 10000000
