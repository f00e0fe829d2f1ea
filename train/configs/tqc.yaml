# TQC (sb3-contrib: truncated quantile critics, SAC's precision variant), "train"
# randomisation.  Numbers as YAML floats (3.0e-4, not 3e-4).
algo: tqc
env:
  randomization: train
  control_rate_hz: 2.5   # 0.4 s decisions: a shorter horizon in steps for SAC's bootstrapped targets
  observe_wind: false
  reward_weights: {}
  navigation_noise: {}
  num_envs: 4
training:
  total_timesteps: 600000
  eval_freq: 25000
  eval_episodes: 100
  eval_seed: 1000000
  checkpoint_freq: 25000
  # The observations are already scaled to order one; running statistics would make the
  # normalised observations stored in the replay buffer go stale as they drift.
  normalize_observations: false
  normalize_reward: true
  # tanh-squashed actions cannot hold |a| = 1; the band 1 <= |a| <= 1.25 saturates the thruster
  action_bound: 1.25
  torch_threads: 1
algorithm:
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.995                # 1/(1 - gamma) = 200 steps of 0.4 s = 80 s, longer than a ~65 s descent
  tau: 0.005
  train_freq: 1               # every vector step (4 transitions) ...
  gradient_steps: 4           # ... 4 gradient steps: one update per transition
  top_quantiles_to_drop_per_net: 2   # the sb3-contrib default: overestimation control
  ent_coef: auto_0.1           # start at 0.1 (SB3's default is 1): less early random thrust
  policy_kwargs:
    net_arch: [128, 128]      # 256 x 256 costs ~4x per gradient step: too slow for 2 cores
