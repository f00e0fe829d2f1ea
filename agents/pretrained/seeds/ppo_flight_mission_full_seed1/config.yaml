algo: ppo
env:
  randomization: flight-v2
  control_rate_hz: 10.0
  observe_wind: false
  reward_weights: {}
  navigation_noise: {}
  thrusters: pulsed
  navigation: flight-v2
  observe_propellant: false
  reward: mission
  vehicle:
    thrusters:
      isp_s: 217.5
  num_envs: 16
training:
  total_timesteps: 1000000
  eval_freq: 250000
  eval_episodes: 200
  eval_seed: 10000000
  checkpoint_freq: 200000
  normalize_observations: true
  normalize_reward: true
  action_bound: 1.0
  frame_stack: 1
  residual: flight_law
  residual_bound: 1.0
  select_on: mission
  torch_threads: 1
algorithm:
  learning_rate: 0.0003
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
    - 128
    - 128
    log_std_init: -2.0
