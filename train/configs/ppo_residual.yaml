# PPO on MarsParachute-v0, "train" randomisation, as a residual on the ZEM guidance
# (agents.residual): the env flies ZEM's action plus the agent's, so training starts from ZEM's
# landings (96 % of validation, median miss 0.2 m at 5 Hz) and learns corrections to them.
# Otherwise ppo.yaml.  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo.yaml
training:
  total_timesteps: 1600000     # the shipped PPO's budget
  eval_seed: 10000000         # validation episodes
  residual: zem
algorithm:
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5        # exploration noise 0.22 T_max around ZEM's command
