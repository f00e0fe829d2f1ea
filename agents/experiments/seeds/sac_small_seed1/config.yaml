algo: sac
env:
  randomization: train
  control_rate_hz: 2.5
  observe_wind: false
  reward_weights: {}
  navigation_noise: {}
  thrusters: ideal
  navigation: truth
  observe_propellant: false
  num_envs: 4
training:
  total_timesteps: 600000
  eval_freq: 25000
  eval_episodes: 100
  eval_seed: 10000000
  checkpoint_freq: 25000
  normalize_observations: false
  normalize_reward: true
  action_bound: 1.25
  frame_stack: 1
  residual: none
  residual_bound: 1.0
  torch_threads: 1
algorithm:
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.995
  tau: 0.005
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto_0.1
  policy_kwargs:
    net_arch:
    - 64
    - 64
    optimizer_kwargs:
      fused: true
    use_sde: false
