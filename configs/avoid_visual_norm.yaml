# The closed loop's study with its plan model's visual features standardised before the fusion
# (pam.visual_norm, docs/models.md; docs/results.md, The closed loop's study: visual
# normalisation). On top of configs/avoid_study.yaml:
#
#     snakemake -j2 results-avoid-norm/tables/avoid.csv \
#         --configfile configs/avoid_study.yaml configs/avoid_visual_norm.yaml
#
# Its trainings leave the plateau of what the arm's state alone tells in their first epoch;
# validation still chooses the study's plan model (the thesis' fusion).
results: results-avoid-norm
avoid:
  pam: {plan: {visual_norm: batch}}
