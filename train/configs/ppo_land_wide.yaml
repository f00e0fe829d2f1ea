# PPO on MarsParachute-v0 for landings out of the train distribution: ppo_land's configuration
# on the "wide" randomisation, whose support holds every drawn frozen suite of the ideal env
# (stress and ood then fly in distribution for it).  ppo_wide.yaml is the same with PPO's own
# weights.  Numbers as YAML floats.
base: ppo_land.yaml
env:
  randomization: wide
