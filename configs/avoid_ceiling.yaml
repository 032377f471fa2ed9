# The closed loop's ceiling and floor on the development episodes, before any model is trained
# (docs/architecture.md, Ceilings and floors): the oracle (rollouts of every candidate in MuJoCo) and speed and
# separation monitoring against the uncontrolled arm, with the study's candidates
# (configs/avoid_study.yaml: the cheap escapes beside hold / retract / reverse), 8 validation
# and 8 test episodes of 1-Bar Clockwise (the quick profile's, avoid.test_seed unset). No PAM
# or DDM runs: the whole closed loop of these three controllers is 7 jobs.
#
#     snakemake -j1 --configfile configs/avoid_ceiling.yaml \
#         results-avoid-ceiling/tables/avoid.csv results-avoid-ceiling/figures/avoid_tradeoff.png
results: results-avoid-ceiling
avoid:
  controllers: [none, ssm, oracle]
  test_scenarios: [bar1_cw]
  candidates:
    hold: 1
    retract: 2
    reverse: 3
    wait: [1, 2, 3, 4, 5, 6]
    scale: [[0.5, 4], [0.5, 8], [1.5, 6], [2.0, 6]]
    lift: [[0.3, 0], [0.5, 0], [0.5, 2]]
