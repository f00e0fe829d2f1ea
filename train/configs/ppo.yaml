# PPO on MarsParachute-v0, "train" randomisation.  Numbers as YAML floats (3.0e-4, not 3e-4).
algo: ppo
env:
  randomization: train
  control_rate_hz: 5.0        # 300 decisions per descent: shorter credit assignment than 10 Hz
  observe_wind: false
  reward_weights: {}          # RewardWeights defaults
  navigation_noise: {}
  num_envs: 16
training:
  total_timesteps: 1600000     # the shipped ppo's budget
  eval_freq: 100000
  eval_episodes: 100
  eval_seed: 1000000
  checkpoint_freq: 200000
  normalize_observations: true
  normalize_reward: true
  torch_threads: 1
algorithm:
  learning_rate: 3.0e-4
  n_steps: 512                # x 16 envs = 8192 transitions per update
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.0
