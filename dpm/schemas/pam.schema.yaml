$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `pam` section (config.schema.yaml names every section).
type: object
additionalProperties: false
required: [grid, window, horizons, pos_weight, channels, epochs, batch_size, lr]
properties:
  grid:
    type: object
    additionalProperties: false
    required: [cells, conditioning, modalities]
    properties:
      cells: {type: array, minItems: 1, items: {enum: [ConvLSTM, ConvGRU]}}
      conditioning: {type: array, minItems: 1, items: {enum: [SA, none]}}
      modalities: {type: array, minItems: 1, items: {enum: [D, F, DF]}}
  window: {type: integer, minimum: 0, description: "j: the model sees frames t-j..t"}
  horizons: {type: integer, minimum: 1, description: "k: predictions p_t+1..p_t+k"}
  pos_weight: {type: number, exclusiveMinimum: 0, description: w of Eq. 3.8}
  channels:
    type: array
    minItems: 1
    items: {type: integer, minimum: 1}
    description: ConvLSTM/ConvGRU widths, one layer each (Fig. 3.5), strided by pam.strides
  epochs: {type: integer, minimum: 1}
  batch_size: {type: integer, minimum: 1}
  lr: {type: number, exclusiveMinimum: 0}
  strides:
    type: [array, "null"]
    default: null
    minItems: 1
    items: {type: integer, minimum: 1, maximum: 2}
    description: input-path stride per layer (default 2 each); as long as channels (checked
      by dpm.config.validate_config); configs/paper.yaml's [1, 2, 2, 2, 2] is Fig. 3.5's
  extra:
    type: array
    uniqueItems: true
    items: {type: string, pattern: "^Conv(LSTM|GRU)(-SA)?-(D|F|DF)$"}
    description: configurations trained beside pam.grid's cross product (quick, the thesis'
      SA-DF pair without the vision-only DF), named as the grid names them
  baselines:
    type: array
    uniqueItems: true
    items: {enum: [SA-only]}
    description: models trained and scored beside the grid; SA-only = the SA encoder and
      dense head with no frames (Eq. 3.8, the grid's training and selection protocol)
  seeds:
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 0}
    description: training seeds; the first's models are results/models/pam/{config}, each
      other's results/models/pam/seed{s}/{config}; more than one adds
      results/tables/seeds.csv (configs/seeds.yaml). Absent = [seed]
  dense:
    type: array
    default: [256]
    items: {type: integer, minimum: 1}
    description: widths of the dense layers between the fused features and the k logits
  sa_encoder:
    enum: [gru, lstm, dense]
    default: gru
    description: encoder of the window's states/actions
  augment:
    type: object
    default: {}
    additionalProperties: false
    description: training-time augmentation of the frames (dpm/pam/augment.py); absent = none
    properties:
      shift: {type: integer, minimum: 0, description: "pixels: each window moved by up to +-s"}
      brightness: {type: number, minimum: 0, maximum: 1, description: grayscale gain and offset}
      depth_noise: {type: number, minimum: 0, description: "std on the depth's [0, 1] scale"}
  sa_hidden: {type: integer, minimum: 1, default: 64, description: width of the SA encoder's features}
  visual_norm:
    enum: [none, batch]
    default: none
    description: >-
      batch: the cell stack's features standardised (BatchNorm1d, no affine) before they are
      concatenated with the SA features (beyond the thesis: without it a model can sit on the
      states' plateau for many epochs, docs/models.md); none (absent) = the thesis' fusion,
      and the model header and params hash are those without the key
  plan_steps:
    type: integer
    minimum: 1
    maximum: 50
    default: 1
    description: >-
      m: the SA encoder reads s_t and the plan a_t..a_t+m-1 (the episode's next actions,
      zeros past its end; thesis ch. 5), 28 + 7m values a step; absent = 1, the thesis'
      [s_t, a_t]. Recorded in the model header's config only when > 1; the closed loop's plan
      model sets it through avoid.pam.plan
  patience:
    type: integer
    minimum: 1
    default: 5
    description: early stopping after this many epochs without a lower bar1_cw val loss
  mode:
    enum: [window, sequence]
    default: window
    description: window = the thesis' protocol (j+1 frames per sample); sequence = one pass
      over chunks scores every step (state sees the whole chunk)
  sequence_length: {type: integer, minimum: 2, default: 20, description: chunk length in sequence mode}
  precision:
    enum: [auto, bf16, fp32]
    default: auto
    description: >-
      auto = bf16 where the hardware computes it natively (avx512_bf16 / AMX, a bf16 GPU),
      fp32 elsewhere; bf16 = autocast for convs and linears (emulated, 8-12x slower, on a
      CPU without bf16); recorded in the model's numerics
  implementation:
    enum: [fast, plain]
    default: fast
    description: >-
      fast = the CPU fast path (dpm/pam/fast/) where it runs, plain = the plain cells
      everywhere; recorded in the model, so evaluation, saliency and the stream follow it
