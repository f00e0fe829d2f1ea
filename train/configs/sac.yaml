# SAC on MarsParachute-v0, "train" randomisation.  Numbers as YAML floats (3.0e-4, not 3e-4).
algo: sac
env:
  randomization: train
  control_rate_hz: 5.0
  observe_wind: false
  reward_weights: {}
  navigation_noise: {}
  num_envs: 4
training:
  total_timesteps: 400000
  eval_freq: 50000
  eval_episodes: 100
  eval_seed: 1000000
  checkpoint_freq: 50000
  normalize_observations: true
  normalize_reward: false
  torch_threads: 1
algorithm:
  learning_rate: 3.0e-4
  buffer_size: 400000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.995
  tau: 0.005
  train_freq: 4               # with 4 envs: 16 transitions, then ...
  gradient_steps: 4           # ... 4 gradient steps (one per 4 transitions)
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]      # 256 x 256 costs ~4x per gradient step: too slow for 2 cores
