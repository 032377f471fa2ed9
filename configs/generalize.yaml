# Generalization overlay (issue 18, item 8; docs/results.md "Generalization: side or direction?").
# The quick profile with pam.grid cut to its best configuration by validation MCC (ConvGRU-SA-F,
# docs/results.md), no SA-DF pair and no SA-only baseline: one model to train per run.
# Use: snakemake -j2 --configfile configs/generalize.yaml results/tables/generalization.csv
pam:
  grid: {cells: [ConvGRU], conditioning: [SA], modalities: [F]}
  extra: []
  baselines: []
evaluate:
  saliency_config: ConvGRU-SA-F   # must be a configuration of the cut grid
