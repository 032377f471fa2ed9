# dpm default ("quick") profile: the whole thesis pipeline on a 2-core laptop in minutes.
# configs/tiny.yaml (tests) and configs/paper.yaml (thesis scale) overlay this file.
seed: 0
threads: 1
results: results   # this profile's folder: every artifact, log and benchmark of its run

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
  episodes: {train: 8, val: 2, test: 10}   # 10 test episodes a scenario (bar1_cw: 20, below)
  bar_speed: {mean: 1.2, std: 0.35, corr: 0.9}   # rad/s; AR(1) around the mean (§4.1)
  # policy: constant  # the periodic policy (absent: the same). `varied` interrupts it with
  #                   # random maneuvers and needs `maneuvers` (configs/varied.yaml):
  # maneuvers: {kinds: [hold, retract, reverse], rate: 0.03, duration: [3, 12]}
  #   rate: probability a task step starts one; duration: [lo, hi] steps (dpm/simulate/maneuvers.py)

# The thesis' six scenarios (§4.1.4, Fig. 4.1 / 4.4). Bar 1 (nearer the robot) sweeps the wrist
# and hand at 1.2 m; bar 2 stands further out with a longer rod at 1.0 m. A new scenario is one
# more entry (docs/scenarios.md); `train: true` marks the scenarios the PAMs train on.
scenarios:
  bar1_cw:
    name: 1-Bar Clockwise
    train: true
    episodes: {test: 20}   # the headline's test split: the best MCC's 95 % interval within +-0.05
    bars: [{pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: cw}]
  bar1_ccw:
    name: 1-Bar Anti-Clockwise
    bars: [{pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: ccw}]
  bar2_cw_cw:
    name: 2-Bars Clockwise, Clockwise
    bars:
      - {pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: cw}
      - {pivot: [1.0, -1.9], height: 1.0, length: 1.35, direction: cw}
  bar2_cw_ccw:
    name: 2-Bars Clockwise, Anti-Clockwise
    bars:
      - {pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: cw}
      - {pivot: [1.0, -1.9], height: 1.0, length: 1.35, direction: ccw}
  bar2_ccw_cw:
    name: 2-Bars Anti-Clockwise, Clockwise
    bars:
      - {pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: ccw}
      - {pivot: [1.0, -1.9], height: 1.0, length: 1.35, direction: cw}
  bar2_ccw_ccw:
    name: 2-Bars Anti-Clockwise, Anti-Clockwise
    bars:
      - {pivot: [1.4, -1.1], height: 1.2, length: 1.0, direction: ccw}
      - {pivot: [1.0, -1.9], height: 1.0, length: 1.35, direction: ccw}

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
  extra: [ConvLSTM-SA-DF, ConvGRU-SA-DF]   # the thesis' SA-DF (§4.1.3), no vision-only DF
  baselines: [SA-only]       # scored beside the grid: states and actions, no frames
  # seeds: [0]               # training seeds (absent: [seed]); configs/seeds.yaml: five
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
  # plan_steps: 3  # SA reads s_t and the plan a_t..a_t+2 (ch. 5); absent = 1, the thesis
  patience: 3      # early stopping on bar1_cw val loss
  mode: window     # the thesis' protocol; `sequence` trains faster (docs/models.md)
  sequence_length: 20
  precision: auto  # bf16 autocast where the hardware has it (avx512_bf16/AMX), else fp32
  implementation: fast   # fast (dpm/pam/fast/, CPU) | plain (dpm/pam/cells.py everywhere)

evaluate:
  saliency_config: ConvLSTM-SA-D   # Fig. 4.8
  saliency_horizon: 5             # p_t+5, as Fig. 4.8
  batch_size: 256
  bootstrap: {samples: 1000, level: 0.95}   # intervals: whole episodes resampled
  lead_quiet: 5      # lead_times.csv: a firing whose target is a contact-free step in the 5
  lead_tolerance: 1  # steps before the onset, more than 1 step early, is a false alarm

hri:             # thesis §4.2: simulated subjects touch or feint the moving arm (dpm/hri)
  subjects: 8                            # thesis: 13 (configs/paper.yaml)
  folds: {train: 4, val: 2, test: 2}     # leave-subjects-out; thesis 9/1/3
  rotate: 0                              # rotating folds: turn the subject order by r test folds
  steps: 500                             # 100 s at 5 Hz per subject; thesis ~3000 (10 min)
  resolution: 32
  camera:                                # the robot's own view of where people approach and
    eye: [0.4, 0.4, 1.6]                 # touch (thesis §4.2, Fig. 4.7-4.8): head height,
    target: [0.5, -1.0, 1.05]            # facing the approach sectors; a palm ~3.2 px across
    fovy: 31.0                           # near contact (tables/hri_visibility.csv)
  arm_grey: 0.95                         # links light, clothing dark, skin between
  grid: {cells: [ConvLSTM, ConvGRU], conditioning: [SA, none], modalities: [D, F]}  # Tab. 4.7/4.8
  baselines: [SA-only]                   # the floor beside the grid: the PAM without frames
  feint_fraction: 0.45                   # thesis: 40-50 % of the interactions
  divergence_steps: [3, 10]              # a feint leaves its touch's plan d steps before contact
  state_noise: 0.0                       # std of Gaussian noise on every state component
  force_range: [2.0, 50.0]               # N: every touch's peak force lies inside (tested)
  contact:                               # the palm: soft contact on a sprung 0.4 kg sphere
    solref: [0.02, 1.0]
    solimp: [0.9, 0.95, 0.005]
    palm_stiffness: 800.0                # N/m: a pushing human arm's stiffness
  people:                                # per-subject draws, uniform in these ranges
    stature: [1.55, 1.95]                # m
    arm_ratio: [0.31, 0.35]              # shoulder-to-palm / stature
    leg_ratio: [0.50, 0.55]              # hip height / stature
    girth: [0.12, 0.19]                  # torso radius, m
    walk_speed: [0.8, 1.4]               # m/s
    sector: [-85, -65]                   # deg: centre of a subject's approach sector (the
    sector_width: 20                     # deg   camera looks along -86 deg)
    right_handed: 0.85
    reach_s: [0.9, 1.6]                  # s
    push_depth: [0.04, 0.07]             # m: how far a push presses into the arm
    grey: [0.10, 0.35]                   # clothing grey levels (below skin, far below the links)
    skin: [0.50, 0.70]
  timing:
    idle_s: [0.2, 0.6]                   # s
    walk_m: [0.6, 1.0]                   # m, in and out
    hold_s: [0.1, 0.2]                   # s: a touch's contact lasts ~4 steps (docs/results.md)
    wait_s: [0.2, 0.6]                   # s
  heldout:                               # beyond the thesis: kinds of people outside the ranges
    child: {stature: [1.10, 1.30]}       # above, each one subject evaluated by every model, its
    clothing: {grey: [0.92, 1.0]}        # hri.people with these ranges replaced: children's
    sector: {sector: [-125, -110]}       # stature, white clothing, another approach sector
  heldout_steps: 300                     # control steps of each held-out session
  curve:                                 # learning curve, on request: tables/hri_curve.csv
    configs: [ConvGRU-SA-D, SA-only, ConvGRU-F]   # best by validation MCC, baseline, grayscale
    subjects: [2, 4, 8, 16]              # training subjects at `steps` (beyond the train fold:
    steps: 500                           # extra subjects, simulated for the curve alone)
    long: {subjects: 4, steps: [250, 500]}   # the train fold's first 4, sessions cut
    samples: 12000                       # training samples a model sees: epochs = samples / set
    max_epochs: 30
  label: {quantile: 0.98}                # the HRI labels' threshold (label.quantile: the bars')
  pam: {epochs: 6, lr: 0.003}            # HRI training (pam.*: the bars'); at 1e-3 and 3
                                         # epochs the models stayed near the base rate; chosen
                                         # on the validation subjects (docs/results.md)

avoid:           # thesis ch. 5 (future work): the arm moves out of the way of what it anticipates
  # its PAMs train on varied episodes of this scenario, where every setting is chosen on
  # validation (avoid.train_scenarios, absent here: the scenarios its PAMs train on instead;
  # configs/avoid_both_directions.yaml trains on both single-bar directions)
  scenario: bar1_cw
  # the maneuvers of its varied training episodes (simulate.maneuvers' keys): twice the rate of
  # configs/varied.yaml, so that what a maneuver changes is seen often
  maneuvers: {kinds: [hold, retract, reverse], rate: 0.06, duration: [3, 12]}
  data: {train: 24, val: 4, test: 10}    # varied episodes of 200 steps (simulate.steps) per split
  # counterfactual training data (dpm avoid-branch): varied episodes of avoid.steps whose state,
  # at a random `rate` of their steps, is copied and every candidate rolled out (absent: none)
  branches: {episodes: 24, rate: 0.1}
  # avoid.dagger (absent here; configs/avoid_study.yaml runs two): DAgger-style rounds, branches
  # from the plan controller's own closed-loop episodes added to its model's training data
  pam: {plan: {plan_steps: 10}}          # each role's pam keys: the plan model reads a_t..a_t+9
  models: {vision: ConvLSTM-D, sa: ConvLSTM-SA-D, plan: ConvLSTM-SA-D}   # each role's PAM
  # the plan controller beside its baselines and its ceiling; the ablations (vision: a
  # vision-only PAM, sa: the thesis' PAM of the next action) run with configs/avoid_ablation.yaml
  controllers: [none, reactive, random, ssm, plan, oracle]
  steps: 200                             # control steps of a closed-loop episode (40 s)
  test_scenarios: [bar1_cw, bar2_cw_cw, bar2_cw_ccw, bar2_ccw_cw, bar2_ccw_ccw]   # the two-bar unseen
  episodes: {val: 8, test: 8}            # closed-loop episodes: val of avoid.scenario, test of each
  horizon: 6                             # h: a plan's risk = max(p_t+1 .. p_t+h)
  taus: [0.5, 0.7, 0.8, 0.9, 0.95]       # swept on validation (p weighted, w = 3)
  max_cost: 0.05                         # tau: most contacts avoided at <= this task cost (val)
  random_rates: [0.01, 0.03, 0.08]       # random's sweep on validation (maneuvers a task step)
  # speed and separation monitoring (dpm/avoid/ssm.py): stop within d (m) of a bar's sweep over
  # the next h steps at its speed now, half speed within 2d; d swept on validation
  ssm_distances: [0.05, 0.1, 0.15, 0.2, 0.3]
  # the maneuvers offered (dpm/avoid/plans.py), their durations (steps): a hold of 1 (chosen
  # again every step), a retract, a reverse, and two catch-ups (the task's clock at rate r for
  # d steps, then caught up). With them the oracle reaches what the whole cheap-escape set
  # (wait, slow, lift: configs/avoid_ceiling.yaml) reaches, at a third of its candidates
  # (validation: 100 % avoided at 0.47 % task cost against 100 % at 0.50 %; with hold, retract
  # and reverse alone 100 % at 10.9 %; docs/results.md). avoid.rule (schema default
  # first_safe): the cheapest candidate whose risk is at most tau
  candidates:
    hold: 1
    retract: 2
    reverse: 3
    scale: [[1.5, 6], [2.0, 6]]
  # how the learned controllers' PAMs read the episode (dpm/pam/windowed.py): a fresh window of
  # j+1 frames every decision, as they were trained (schema default `carried`: the recurrent
  # state through all 200 steps; on the study's validation 24 % avoided against 60 %,
  # docs/results.md)
  stream: window
  fixed: {kind: retract, duration: 3}    # reactive's and vision's one maneuver
  bootstrap: {samples: 1000, level: 0.95}   # intervals: episodes resampled (paired)
