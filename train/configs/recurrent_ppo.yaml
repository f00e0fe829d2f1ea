# RecurrentPPO (sb3-contrib, an LSTM policy: infers the wind from the whole history), "train"
# randomisation; otherwise ppo.yaml.  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo.yaml
algo: recurrent_ppo
training:
  total_timesteps: 1600000
  eval_seed: 10000000         # validation episodes choose the best model
algorithm:
  # 16 envs x 128 = 2048 transitions per update in one minibatch of 16 sequences: the LSTM's
  # backward pass steps through each sequence in a Python loop, so its cost grows with the
  # sequence length times the minibatches per epoch.  n_steps 512 in minibatches of 512 trained
  # at 136 env steps/s on one core (3.3 h for 1.6M steps); this at about 970.
  n_steps: 128
  batch_size: 2048
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.0
    lstm_hidden_size: 64
