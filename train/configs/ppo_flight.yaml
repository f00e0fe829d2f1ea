# PPO on the flight setting of MarsParachute-v0: "flight" randomisation, pulsed thrusters and
# the flight navigation solution; the shipped ppo_flight's configuration, otherwise ppo.yaml.
# Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo.yaml
env:
  randomization: flight
  thrusters: pulsed
  navigation: flight
  observe_propellant: false
  reward_weights:
    success: 10.0             # a landing outweighs the ~14 kg (2.8 units) a far one needs
    propellant: 0.2           # per kg (default 0.5)
training:
  total_timesteps: 2000000
  eval_seed: 10000000         # validation episodes choose the best model
