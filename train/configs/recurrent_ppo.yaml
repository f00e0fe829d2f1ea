# RecurrentPPO (sb3-contrib, an LSTM policy: infers the wind from the whole history), "train"
# randomisation.  Numbers as YAML floats (3.0e-4, not 3e-4).
algo: recurrent_ppo
env:
  randomization: train
  control_rate_hz: 5.0        # 300 decisions per descent: shorter credit assignment than 10 Hz
  observe_wind: false
  reward_weights: {}          # RewardWeights defaults
  navigation_noise: {}
  num_envs: 16
training:
  total_timesteps: 1600000    # the shipped PPO's budget
  eval_freq: 100000
  eval_episodes: 100
  eval_seed: 10000000         # validation episodes choose the best model
  checkpoint_freq: 200000
  normalize_observations: true
  normalize_reward: true
  torch_threads: 1
algorithm:
  learning_rate: 3.0e-4
  # 16 envs x 128 = 2048 transitions per update in one minibatch of 16 sequences: the LSTM's
  # backward pass steps through each sequence in a Python loop, so its cost grows with the
  # sequence length times the minibatches per epoch.  n_steps 512 in minibatches of 512 trained
  # at 136 env steps/s on one core (3.3 h for 1.6M steps); this at about 970.
  n_steps: 128
  batch_size: 2048
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.0
    lstm_hidden_size: 64
