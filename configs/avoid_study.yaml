# The closed loop's study (docs/results.md, "The closed loop: the study"): the cheap escapes
# offered, speed and separation monitoring beside the learned controllers, and a test that
# resolves, on sealed episodes of their own. Its controllers, candidates, stream and cost limit
# (avoid.max_cost 0.05: the oracle's goal, >= 90 % avoided at <= 5 % task cost) are the quick
# profile's (config.yaml); the study runs more episodes, from seeds of their own.
#
#     snakemake -j2 --configfile configs/avoid_study.yaml results-avoid-study/tables/avoid.csv
#
# Power (python -m bench.avoid_power: the paired episode bootstrap on 48 development episodes of
# the uncontrolled arm, 5.1 contacts an episode on 1-Bar Clockwise, 8.4 on the two-bar ones):
# 48 test episodes of 1-Bar Clockwise (about 240 contacts) give the avoided share a 95 %
# interval of +-6.1 points at 60 % avoided, +-3.6 at 90 %; 24 validation episodes +-8.4 / +-5.1;
# 16 episodes of a two-bar scenario +-7.7 / +-4.7 (a controller that also causes contacts has
# wider ones: these are the floor). `avoid.study` states the minimum the claims need: a config below it is refused
# naming the key (exit 2). Every choice (tau, lambda, d, rate) is made on validation; the test
# episodes come from their own seed namespace (avoid.test_seed), never used in development.
results: results-avoid-study
avoid:
  taus: [0.5, 0.8, 0.9, 0.95]            # swept on validation (each a run of 24 episodes)
  lambdas: [0.02, 0.05, 0.1, 0.2, 0.5]   # the cost-aware rule's (avoid.rule: cost_aware)
  test_seed: 1                           # the study's own test episodes
  # two DAgger-style rounds of the plan model (dpm avoid-branch --model, dpm avoid-keep): the
  # branches of 24 closed-loop episodes of the last round's plan controller added to its
  # training data each round; the test runs use the last round that improved validation
  dagger: {rounds: 2, episodes: 24, rate: 0.1}
  episodes: {val: 24, test: 16, test_of: {bar1_cw: 48}}
  study: {val: 24, test: 16, test_of: {bar1_cw: 40}}
