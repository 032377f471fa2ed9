# The closed loop's ablations beside the plan controller (docs/results.md, The closed loop): the
# thesis' PAM of the next action (sa: states and a_t, every candidate's first action scored) and
# a vision-only PAM (vision: one fixed maneuver when its risk fires). The quick profile leaves
# them out to keep its closed loop short; this overlay adds their training and runs to the same
# results folder (the choice, made with them beside the others, and the test runs that read it
# run again; nothing upstream does).
#
#     snakemake -j2 results/tables/avoid.csv results/tables/avoid_models.csv \
#         --configfile configs/avoid_ablation.yaml
avoid:
  controllers: [none, reactive, random, ssm, vision, sa, plan, oracle]
