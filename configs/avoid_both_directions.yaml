# The closed loop's study with its PAMs trained on both single-bar directions (docs/results.md,
# The closed loop's study: trained on both directions). On top of configs/avoid_study.yaml:
#
#     snakemake -j2 results-avoid-both/tables/avoid.csv \
#         --configfile configs/avoid_study.yaml configs/avoid_both_directions.yaml
#
# The thesis trains on 1-Bar Clockwise alone and finds that its models cannot anticipate a
# first bar turning the other way (section 4.1.4); here the varied episodes and branches of
# 1-Bar Anti-Clockwise join every PAM's training data, the two-bar scenarios stay unseen and
# every setting is still chosen on 1-Bar Clockwise's validation episodes. On both directions'
# data the depth plan model stays on a plateau (validation loss 0.50, what the arm's state
# alone tells) for 9 epochs; the grayscale one leaves it after 6, so the plan model reads
# grayscale frames and trains up to 24 epochs (patience 5), each DAgger-style round continuing
# from the last round's weights.
results: results-avoid-both
avoid:
  train_scenarios: [bar1_cw, bar1_ccw]
  models: {plan: ConvLSTM-SA-F}
  pam: {plan: {plan_steps: 10, epochs: 24, patience: 5}}
  dagger: {rounds: 2, episodes: 24, rate: 0.1, warm_start: true}
