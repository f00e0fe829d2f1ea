# ppo_flight_mission_full.yaml with the separation's shaping (training.separation_shaping 5,
# train.shaping): flight_law's mission failures within reach at its fix are mostly unsafe
# separations, and the mission reward does not say which unsafe hand-over was nearly safe; the
# shaping charges the payload's tilt and rate beyond the limits (evaluation and selection fly the
# mission reward alone).  Numbers as YAML floats (3.0e-4, not 3e-4).
base: ppo_flight_mission_full.yaml
training:
  separation_shaping: 5.0
