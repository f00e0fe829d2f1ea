# RecurrentPPO (an LSTM policy: a memory of the descent before and across the first fix) on
# flight setting v2 for the mission, as a bounded residual on flight_law: ppo_flight_mission.yaml
# with recurrent_ppo.yaml's algorithm.  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission.yaml
algo: recurrent_ppo
training:
  total_timesteps: 500000      # the LSTM trains at 0.4 of PPO's speed (python -m train.bench)
  eval_freq: 125000
algorithm:
  n_steps: 128
  batch_size: 2048
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -2.0
    lstm_hidden_size: 64
