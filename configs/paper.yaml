# Thesis scale (overlay on config.yaml): 64x64 frames, Fig. 3.5 widths, the full grid plus DF.
# Hours on a CPU; meant for a GPU or a cluster (profiles/slurm).
results: results-paper
babble:
  steps: 100000
simulate:
  resolution: 64
  steps: 319   # T - j - k = 300 windows an episode: 90 x 300 = 27000 train (Table 4.1),
  episodes: {train: 90, val: 10, test: 20}   # 20 x 300 = 6000 test windows (Table 4.2)
ddm:
  epochs: 100
label:
  mc_passes: 100
pam:
  grid:
    cells: [ConvLSTM, ConvGRU]
    conditioning: [SA, none]
    modalities: [D, F, DF]
  # Fig. 3.5: 64x64x1 -> 64x64x32 (stride 1) -> 32x32x32 -> 16x16x64 -> 8x8x64 -> 4x4x128
  # (the 32x32 layer's width is not printed; docs/models.md, "The paper stack")
  channels: [32, 32, 64, 64, 128]
  strides: [1, 2, 2, 2, 2]
  epochs: 30
hri:
  subjects: 13
  folds: {train: 9, val: 1, test: 3}   # §4.2
  steps: 3000                          # ~10 min a subject at 5 Hz
  resolution: 64
  grid: {cells: [ConvLSTM, ConvGRU], conditioning: [SA, none], modalities: [D, F]}
  timing:                              # unhurried people; the quick profile's waits are shorter
    idle_s: [0.3, 1.5]
    walk_m: [1.0, 1.8]
    hold_s: [0.1, 0.2]
    wait_s: [0.3, 1.5]
  heldout_steps: 1500                  # each held-out kind, ~5 min
  pam: {epochs: 30, lr: 0.001}         # as the bars' (the quick profile's 6 at 3e-3: its HRI time)
