# PPO on the flight setting as a residual on the PID (agents.residual): the env flies the PID's
# action plus the agent's, so training starts from the PID's landings and learns corrections
# to them.  Otherwise ppo_flight.yaml with the reward weights of the ppo_flight shipped when
# this was tried (success bonus 4, 0.2 per kg).  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight.yaml
env:
  reward_weights: {success: 4.0, propellant: 0.2}
training:
  residual: pid               # the PID flown at 5 Hz (ppo_flight's rate) lands as often as at 10 Hz
algorithm:
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5        # exploration noise 0.22 T_max around the PID's command
