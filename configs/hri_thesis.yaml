# The HRI experiment at the thesis' amount of data (overlay on config.yaml; docs/results.md
# "Human-robot interaction at the thesis' size"): 14 subjects, folds 9 / 2 / 3 (§4.2's 9 / 1 / 3
# with a second validation subject, so that the model and its threshold are chosen on more
# than one person: docs/architecture.md, Deviations), ~10
# minutes a subject at 5 Hz, the 8-configuration grid of Tables 4.7 / 4.8. Everything else is
# the quick profile's: its people, its timing, its 32 x 32 frames and PAM stack (64 x 64 and the
# Fig. 3.5 stack are configs/paper.yaml's: hours on a CPU), its babble and DDM.
# Use:      snakemake -j2 --configfile configs/hri_thesis.yaml \
#             results-hri-thesis/tables/hri_test.csv results-hri-thesis/figures/hri_ahead.png
results: results-hri-thesis   # its own folder: the quick results/ stay as they are
hri:
  subjects: 14
  folds: {train: 9, val: 2, test: 3}   # §4.2: 9 / 1 / 3; selection on two people
  steps: 3000                          # 10 min a subject at 5 Hz
  heldout_steps: 1500                  # each held-out kind, 5 min
  pam: {epochs: 3, lr: 0.003}          # 3 epochs of 9 subjects: 2.3x the quick profile's
                                       # updates; what fits 75 minutes on 2 cores
  # The learning curve (dpm/hri/curve.py): the same validation and test subjects, training sets
  # of 4 to 36 subjects at 500 steps (27 extra subjects simulated), and the train fold's 9 at
  # 500, 1500, 3000 steps. Target: results-hri-thesis/tables/hri_curve.csv
  curve:
    configs: [ConvLSTM-SA-D, SA-only, ConvGRU-F]   # the grid's best depth and grayscale ones by
                                                   # validation MCC (docs/results.md), the floor
    subjects: [4, 9, 18, 36]
    steps: 500
    long: {subjects: 9, steps: [500, 1500, 3000]}
    samples: 27000     # one pass over the 9 x 3000-step set; a 4 x 500 set: 14 epochs
    max_epochs: 30
