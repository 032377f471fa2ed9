# Generalization overlay (docs/results.md "Generalization: side or direction?",
# docs/scenarios.md "The generalization overlay"): the quick profile with
#  - pam.grid cut to the quick profile's best configuration by validation MCC (ConvGRU-SA-F,
#    docs/results.md), no SA-DF pair and no SA-only baseline: one model to train per run;
#  - the mirrored control: bar 1 with its post reflected across the arm's vertical plane
#    (python -m bench.approach prints the reflection and from which side each bar strikes);
#  - the fix: the PAM trains on single bars of both directions (bar1_cw and bar1_ccw), so the
#    four two-bar scenarios are left out of training (generalization.csv's seen_in_training).
# Use:      snakemake -j2 results-generalize/tables/generalization.csv \
#             --configfile configs/generalize.yaml
# Control (trained on bar1_cw alone): add configs/generalize_cw_only.yaml after it.
results: results-generalize   # its own folder: the quick results/ stay as they are
pam:
  grid: {cells: [ConvGRU], conditioning: [SA], modalities: [F]}
  extra: []
  baselines: []
evaluate:
  saliency_config: ConvGRU-SA-F   # must be a configuration of the cut grid
scenarios:
  # Snakemake puts an overlay's scenarios first, in its order: bar1_cw stays the first training
  # scenario (the primary one: its val split chooses thresholds, its test split is test.csv's)
  bar1_cw:
    train: true
  bar1_ccw:
    train: true
  mirror_cw:       # post on the arm's other side; turns and strikes as bar1_cw does
    name: 1-Bar Mirrored, Clockwise
    bars: [{pivot: [0.9, -1.6], height: 1.2, length: 1.0, direction: cw}]
  mirror_ccw:      # the mirror image of bar1_cw: other side, other direction, other push
    name: 1-Bar Mirrored, Anti-Clockwise
    bars: [{pivot: [0.9, -1.6], height: 1.2, length: 1.0, direction: ccw}]
