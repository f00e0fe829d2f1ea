# PPO on MarsParachute-v0 for precision, "train" randomisation: the shipped PPO's configuration
# with ten times the terminal miss weight (issue 14: a terminal-precision reward weight; 10
# chosen over 5 and 20 on validation episodes by the median miss).  Numbers as YAML floats.
base: ppo.yaml
env:
  reward_weights:
    miss: 10.0                # per 100 m of miss at the hand-over (default 1.0)
training:
  total_timesteps: 1600000
  eval_seed: 10000000         # validation episodes choose the best model
