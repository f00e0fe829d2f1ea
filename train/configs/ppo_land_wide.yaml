# PPO on MarsParachute-v0 for landings out of the train distribution: ppo_land's configuration
# on the "wide" randomisation, whose support holds every drawn frozen suite of the ideal env
# (stress and ood then fly in distribution for it), for twice the steps (on wide's validation
# episodes 3,200,000 steps landed more often than 1,600,000 on each of three seeds).  ppo_wide.yaml is
# the wide randomisation with PPO's own weights.  Numbers as YAML floats.
base: ppo_land.yaml
env:
  randomization: wide
training:
  total_timesteps: 3200000
