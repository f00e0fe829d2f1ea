# PPO on MarsParachute-v0 for landings, "train" randomisation, as a residual on the ZEM guidance:
# ppo_residual's configuration with ppo_land's weights toward landing (a success bonus of 10,
# 10 per 100 m of miss, 0.2 per kg).  With the default weights (0.5 per kg) the residual learns
# to save propellant and loses ZEM's landings outside the training winds.  Numbers as YAML floats.
base: ppo_residual.yaml
env:
  reward_weights:
    miss: 10.0                # per 100 m of miss at the hand-over (default 1.0), as ppo_land
    success: 10.0             # as ppo_land
    propellant: 0.2           # per kg (default 0.5), as ppo_land
training:
  residual_bound: 0.25        # the agent corrects ZEM by at most 0.25 T_max
