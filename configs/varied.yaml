# Varied overlay (on config.yaml): the arm's periodic task interrupted at random by the
# maneuvers a closed-loop controller uses (hold, retract, reverse; dpm/simulate/maneuvers.py),
# in its own folder. The labels on those episodes against the contact truth:
#   snakemake -j2 results-varied/tables/labels.csv --configfile configs/varied.yaml
results: results-varied
simulate:
  policy: varied
  # a maneuver starts on 3 % of the task's steps (about one every 7 s of task), lasting 3-12
  # steps (0.6-2.4 s; a retract's legs of up to 6 steps each come on top)
  maneuvers: {kinds: [hold, retract, reverse], rate: 0.03, duration: [3, 12]}
