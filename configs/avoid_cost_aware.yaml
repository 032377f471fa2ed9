# The study's cost-aware rule (stack on configs/avoid_study.yaml): the oracle and the sa / plan
# controllers choose the candidate minimising lambda x risk + task cost (dpm/avoid/controllers.py),
# lambda swept on validation (avoid.lambdas) instead of tau.
#
#     snakemake -j2 --configfile configs/avoid_study.yaml configs/avoid_cost_aware.yaml \
#         results-avoid-cost-aware/tables/avoid.csv
results: results-avoid-cost-aware
avoid:
  rule: cost_aware
