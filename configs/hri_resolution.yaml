# 32 x 32 or 64 x 64 for the thesis-size HRI overlay (docs/results.md, "Human-robot interaction
# at the thesis' size"): on top of configs/hri_thesis.yaml, one point of its learning curve
# (9 subjects x 500 steps, the validation and test subjects of 10 minutes) for the grid's best
# configuration at 64 x 64, to hold against the same point at 32 x 32 on validation.
#     snakemake -j2 results-hri-64/tables/hri_curve.csv \
#         --configfile configs/hri_thesis.yaml configs/hri_resolution.yaml
results: results-hri-64
hri:
  resolution: 64
  curve:
    configs: [ConvLSTM-SA-D]
    subjects: [9]
    long: {subjects: 9, steps: [500]}
