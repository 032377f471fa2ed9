# The mirrored control of configs/generalize.yaml: the same scenarios, the PAM trained on
# 1-Bar Clockwise alone (as the thesis and config.yaml train it).
# Use: snakemake -j2 results-generalize-cw-only/tables/generalization.csv \
#        --configfile configs/generalize.yaml configs/generalize_cw_only.yaml
results: results-generalize-cw-only
scenarios:
  bar1_ccw:
    train: false
