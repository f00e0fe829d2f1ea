# RL Zoo hyperparameters of train/configs/ppo_flight_mission_coast.yaml, written by `python -m
# train.zoo`: edit the config and rerun it, never this file (tests/test_zoo.py checks that they
# agree).  The reasons for the values are the config's comments.
#
# Train with RL Zoo (pip install -e '.[zoo]'), from the repository root:
#   python -m rl_zoo3.train --algo ppo --env MarsParachute-v0 --gym-packages chute_env \
#       -conf train/zoo/ppo_flight_mission_coast.yml --eval-freq 250000 --eval-episodes 200 \
#       --eval-env-kwargs "randomization:'flight-v2'" "thrusters:'pulsed'" \
#       "navigation:'flight-v2'" "reward:'mission'" "vehicle:{'thrusters': {'isp_s': 217.5}}" \
#       --save-freq 200000 --num-threads 1 --device cpu --seed 0 --log-folder runs/zoo
#
# Given on that command line (the RL Zoo has no key for them in this file): training.eval_freq
# (--eval-freq), training.eval_episodes (--eval-episodes), training.checkpoint_freq (--save-freq),
# training.torch_threads (--num-threads), the device (cpu), and the env settings again, those that
# differ from the env's defaults (--eval-env-kwargs): RL Zoo 2.8 to 2.9.2 build the evaluation env
# from the command line's env kwargs, never from env_kwargs here (it would evaluate the default
# env; a --env-kwargs given on the command line replaces env_kwargs here).
# training.residual flight_law_mission (coast_s 6, taper_s 10): vec_env_wrapper
# agents.residual.ResidualVecEnv, the wrapper python -m train uses (the env flies the law's action
# plus the agent's).
#
# No RL Zoo equivalent:
# - training.eval_seed 10000000: ours draws the evaluation episodes from held-out seeds; the RL
#   Zoo seeds its evaluation env with the training seed (--seed)
# - the best model: ours has the highest evaluation mission success rate (then success rate, then
#   mean reward), the RL Zoo's the highest mean reward
# - checkpoints: ours hold the model, its VecNormalize statistics (python -m train --resume); the
#   RL Zoo's (--save-freq) the model alone
#
# Different:
# - the vector env: the RL Zoo steps n_envs single MarsParachute-v0 envs in a DummyVecEnv: the
#   same episodes as python -m train's batched NativeVecEnv at the same seed
#   (tests/test_vector_env.py), one kernel call per env and step instead of one per step
# - the run folder: the RL Zoo writes its own (monitor CSVs, evaluations.npz, config.yml), not
#   run.json, evaluations.csv and learning_curve.png
MarsParachute-v0:
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 1000000
  normalize: true
  env_kwargs:
    randomization: flight-v2
    control_rate_hz: 10.0
    observe_wind: false
    reward_weights: null
    navigation_noise: null
    thrusters: pulsed
    navigation: flight-v2
    observe_propellant: false
    reward: mission
    vehicle:
      thrusters:
        isp_s: 217.5
  monitor_kwargs: dict(info_keywords=('miss_distance_m', 'fuel_kg', 'payload_excursion_deg', 'is_success'))
  vec_env_wrapper:
  - agents.residual.ResidualVecEnv:
      law: flight_law_mission
      env_kwargs:
        randomization: flight-v2
        control_rate_hz: 10.0
        observe_wind: false
        reward_weights: null
        navigation_noise: null
        thrusters: pulsed
        navigation: flight-v2
        observe_propellant: false
        reward: mission
        vehicle:
          thrusters:
            isp_s: 217.5
      arguments:
        coast_s: 6.0
        taper_s: 10.0
  learning_rate: 0.0003
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.0)
