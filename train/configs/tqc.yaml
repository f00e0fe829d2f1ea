# TQC (sb3-contrib: truncated quantile critics, SAC's precision variant), "train"
# randomisation; otherwise sac.yaml.  Numbers as YAML floats (3.0e-4, not 3e-4).
base: sac.yaml
algo: tqc
algorithm:
  top_quantiles_to_drop_per_net: 2   # the sb3-contrib default: overestimation control
