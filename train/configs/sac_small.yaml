# SAC on a smaller network (64 x 64) with PyTorch's fused Adam: about 1.5x the gradient steps per
# second of sac.yaml on one core, for the issue's 90 minutes per seed; otherwise sac.yaml.
base: sac.yaml
training:
  eval_seed: 10000000   # in-training evaluation on validation episodes (seeds >= 10,000,000)
algorithm:
  policy_kwargs:
    net_arch: [64, 64]
    optimizer_kwargs: {fused: true}   # one kernel per parameter group instead of a loop per tensor
