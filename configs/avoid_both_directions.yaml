# The closed loop's study with its PAMs trained on both single-bar directions (docs/results.md,
# The closed loop's study: trained on both directions). On top of configs/avoid_study.yaml:
#
#     snakemake -j2 results-avoid-both/tables/avoid.csv \
#         --configfile configs/avoid_study.yaml configs/avoid_both_directions.yaml
#
# The thesis trains on 1-Bar Clockwise alone and finds that its models cannot anticipate a
# first bar turning the other way (section 4.1.4); here the varied episodes and branches of
# 1-Bar Anti-Clockwise join every PAM's training data, the two-bar scenarios stay unseen and
# every setting is still chosen on 1-Bar Clockwise's validation episodes. The plan model's visual
# features are standardised before the fusion (pam.visual_norm, as configs/avoid_visual_norm.yaml):
# without it the depth plan model stays on the plateau of what the arm's state alone tells on
# both directions' data. Everything else is the study's.
results: results-avoid-both
avoid:
  train_scenarios: [bar1_cw, bar1_ccw]
  pam: {plan: {visual_norm: batch}}
