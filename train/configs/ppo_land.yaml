# PPO on MarsParachute-v0 for landings, "train" randomisation: ppo_precise's configuration with
# ppo_flight's weighting toward landing (a success bonus of 10, 0.2 per kg; issue 14: land as
# often as the best classical law, ZEM).  Numbers as YAML floats.
base: ppo_precise.yaml
env:
  reward_weights:
    miss: 10.0                # per 100 m of miss at the hand-over (default 1.0), as ppo_precise
    success: 10.0             # a far landing outweighs the propellant it needs (as ppo_flight)
    propellant: 0.2           # per kg (default 0.5)
