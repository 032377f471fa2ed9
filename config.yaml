# dpm default ("quick") profile: the whole thesis pipeline on a 2-core laptop in minutes.
# configs/tiny.yaml (tests) and configs/paper.yaml (thesis scale) overlay this file.
seed: 0
threads: 1

babble:
  steps: 20000
  mu: 0.1          # thesis §4
  sigma: 0.05      # thesis §4
  sampler: bimodal_momentum   # Eq. 3.1
  val_fraction: 0.2
  range: 0.7       # rad: targets stay within HOME +- range (the policy's region; dpm/babble.py)

simulate:
  resolution: 32   # thesis: 64 (configs/paper.yaml)
  steps: 200       # 40 s at 5 Hz
  episodes: {train: 8, val: 2, test: 10}   # 10 test episodes a scenario: intervals over episodes
  bar_speed: {mean: 1.2, std: 0.35, corr: 0.9}   # rad/s; AR(1) around the mean (§4.1)

ddm:
  hidden: 256
  depth: 3
  dropout: 0.1
  epochs: 30
  lr: 0.001
  batch_size: 256
  grid: {hidden: [128, 256], depth: [2, 3], dropout: [0.05, 0.1]}

label:
  mc_passes: 50
  score: bound
  quantile: 0.995
  tolerance: 1      # label-report: a label within +-1 step of a contact counts

pam:
  grid:
    cells: [ConvLSTM, ConvGRU]
    conditioning: [SA, none]
    modalities: [D, F]
  window: 9        # j
  horizons: 10     # k
  pos_weight: 3    # w, Eq. 3.8
  channels: [16, 32, 32]   # thesis: [32, 64, 64, 128] at 64x64 (configs/paper.yaml)
  epochs: 6
  batch_size: 32
  lr: 0.001
  dense: [128]     # dense head after the fused features
  sa_encoder: gru  # the window's standardised states/actions through their own GRU
  sa_hidden: 32
  patience: 3      # early stopping on bar1_cw val loss
  mode: window     # the thesis' protocol; `sequence` trains faster (docs/architecture.md)
  sequence_length: 20
  precision: bf16  # CPU autocast for convs and linears (avx512_bf16/AMX), or fp32
  implementation: fast   # fast (dpm/pam/fast/, CPU) | plain (dpm/pam/cells.py everywhere)

evaluate:
  saliency_config: ConvLSTM-SA-D   # Fig. 4.8
  saliency_horizon: 5             # p_t+5, as Fig. 4.8
  batch_size: 256
  bootstrap: {samples: 1000, level: 0.95}   # intervals: whole episodes resampled
  lead_quiet: 5      # lead_times.csv: a firing whose target is a contact-free step in the 5
  lead_tolerance: 1  # steps before the onset, more than 1 step early, is a false alarm
