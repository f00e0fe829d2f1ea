# PPO on flight setting v2 (navigation v2, its thrusters, flight-v2 randomisation) for the
# mission (reward "mission": the touchdown through the lander's divert and the landed mass), as
# a bounded residual on flight_law (agents.residual): the env flies flight_law's command plus
# the agent's correction, at most 0.25 T_max, so training starts from the law's missions.
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight.yaml
env:
  randomization: flight-v2
  navigation: flight-v2
  control_rate_hz: 10.0       # flight_law's rate (its pulses are whole control periods)
  reward: mission
  vehicle: {thrusters: {isp_s: 217.5}}   # flight-v2's thrusters (chute_env.hardware)
  reward_weights: {}
training:
  total_timesteps: 1000000     # validation missions level from 250k steps on (evaluations.csv)
  eval_freq: 250000
  select_on: mission          # the best model: the most missions on validation episodes
  eval_episodes: 200
  residual: flight_law
  residual_bound: 0.25
algorithm:
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -2.0        # exploration noise 0.14 T_max around the law's command
