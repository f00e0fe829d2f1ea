# PPO on the flight setting as a residual on the PID (agents.residual): the env flies the PID's
# action plus the agent's, so training starts from the PID's landings and learns corrections
# to them.  Otherwise ppo_flight.yaml with the reward weights of the ppo_flight shipped when
# this was tried (success bonus 4, 0.2 per kg).  Numbers as YAML floats (3.0e-4, not 3e-4).
algo: ppo
env:
  randomization: flight
  thrusters: pulsed
  navigation: flight
  observe_propellant: false
  control_rate_hz: 5.0        # as ppo_flight; the PID flown at 5 Hz lands as often as at 10 Hz
  observe_wind: false
  reward_weights: {success: 4.0, propellant: 0.2}
  navigation_noise: {}
  num_envs: 16
training:
  total_timesteps: 2000000
  eval_freq: 100000
  eval_episodes: 100
  eval_seed: 10000000         # validation episodes
  checkpoint_freq: 200000
  normalize_observations: true
  normalize_reward: true
  residual: pid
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
    log_std_init: -1.5        # exploration noise 0.22 T_max around the PID's command
