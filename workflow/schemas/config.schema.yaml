$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  dpm configuration. One top-level section per stage; every key is checked (type, range, enum)
  and unknown keys are refused. Each `dpm` subcommand gets the keys of its section it reads
  (dpm/stages.py), and the scenario definitions it needs.
type: object
additionalProperties: false
required: [seed, results, babble, simulate, scenarios, ddm, label, pam, evaluate, hri, avoid]
properties:
  seed:
    type: integer
    minimum: 0
    description: the only source of randomness; every stage derives its seeds from it
  results:
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    description: >-
      the profile's results folder, a folder name in the project root (results, results-tiny,
      results-paper): every artifact, log and benchmark of the run lies in it
  threads:
    type: integer
    minimum: 1
    description: torch threads per training / inference job (Snakemake `threads:`)

  babble:
    type: object
    additionalProperties: false
    required: [steps, mu, sigma, sampler, val_fraction, range]
    properties:
      steps: {type: integer, minimum: 100, description: babbling triplets to record}
      mu: {type: number, exclusiveMinimum: 0, description: bimodal mean (Eq. 3.1), rad}
      sigma: {type: number, exclusiveMinimum: 0, description: std of each mode (Eq. 3.1), rad}
      sampler:
        enum: [gaussian, bimodal, bimodal_momentum]
        description: Eq. 3.1 is bimodal_momentum; the other two are Fig. 3.1's comparisons
      val_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      range:
        type: number
        exclusiveMinimum: 0
        maximum: 3.2
        description: rad; joint targets stay within HOME +- range (and inside the joint limits)

  simulate:
    type: object
    additionalProperties: false
    required: [resolution, episodes, steps, bar_speed]
    properties:
      resolution: {type: integer, minimum: 16, maximum: 256, description: camera R = C, pixels}
      steps: {type: integer, minimum: 10, description: control steps (5 Hz) per episode}
      episodes:
        type: object
        additionalProperties: false
        required: [train, val, test]
        properties:
          train: {type: integer, minimum: 1}
          val: {type: integer, minimum: 1}
          test: {type: integer, minimum: 1, description: episodes of every test scenario}
      bar_speed:
        type: object
        additionalProperties: false
        required: [mean, std, corr]
        description: bar angular speed = mean * clip(1 + x_t, 0.3, 2), x_t an AR(1) process
        properties:
          mean: {type: number, exclusiveMinimum: 0, maximum: 10, description: rad/s}
          std: {type: number, minimum: 0, maximum: 2, description: stationary std of x_t}
          corr: {type: number, minimum: 0, exclusiveMaximum: 1, description: lag-1 corr of x_t}
      policy:
        enum: [constant, varied]
        description: >-
          constant (absent: the default) runs the periodic policy; varied interrupts it with the
          maneuvers of simulate.maneuvers (dpm/simulate/maneuvers.py), needed then
      maneuvers:
        type: object
        additionalProperties: false
        required: [kinds, rate, duration]
        description: varied's interruptions of the task (read only under policy varied)
        properties:
          kinds:
            type: array
            minItems: 1
            uniqueItems: true
            items: {enum: [hold, retract, reverse]}
            description: drawn uniformly when one starts
          rate:
            type: number
            minimum: 0
            maximum: 1
            description: probability that a task step starts a maneuver
          duration:
            type: array
            minItems: 2
            maxItems: 2
            items: {type: integer, minimum: 1, maximum: 1000}
            description: >-
              [lo, hi] control steps, drawn uniformly, lo <= hi (a retract's steps held at its
              pose; its legs come on top)
    if: {required: [policy], properties: {policy: {const: varied}}}
    then: {required: [maneuvers]}

  scenarios:
    type: object
    minProperties: 1
    description: >
      the bar scenarios (§4.1.4), each a slug (used in paths) -> definition; docs/scenarios.md
    propertyNames: {pattern: "^[a-z][a-z0-9_]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [name, bars]
      properties:
        name: {type: string, minLength: 1, description: the name the tables print}
        train:
          type: boolean
          description: >
            a training scenario: train, val and test splits, its train and val episodes train
            and select every PAM; the others are test-only generalization scenarios
        episodes:
          type: object
          additionalProperties: false
          description: episodes per split for this scenario (default simulate.episodes)
          properties:
            train: {type: integer, minimum: 1}
            val: {type: integer, minimum: 1}
            test: {type: integer, minimum: 1}
        bars:
          type: array
          minItems: 1
          description: nearest bar first
          items:
            type: object
            additionalProperties: false
            required: [pivot, height, length, direction]
            properties:
              pivot:
                type: array
                items: {type: number}
                minItems: 2
                maxItems: 2
                description: post position (x, y), m, robot base at the origin
              height: {type: number, exclusiveMinimum: 0, maximum: 3, description: rod height, m}
              length: {type: number, exclusiveMinimum: 0, maximum: 3, description: rod length, m}
              direction: {enum: [cw, ccw], description: seen from above}
              speed:
                type: object
                additionalProperties: false
                description: this bar's speed process (default simulate.bar_speed)
                properties:
                  mean: {type: number, exclusiveMinimum: 0, maximum: 10}
                  std: {type: number, minimum: 0, maximum: 2}
                  corr: {type: number, minimum: 0, exclusiveMaximum: 1}

  ddm:
    type: object
    additionalProperties: false
    required: [hidden, depth, dropout, epochs, lr, batch_size, grid]
    properties:
      hidden: {type: integer, minimum: 1}
      depth: {type: integer, minimum: 1}
      dropout: {type: number, minimum: 0, exclusiveMaximum: 1}
      epochs: {type: integer, minimum: 1}
      lr: {type: number, exclusiveMinimum: 0}
      batch_size: {type: integer, minimum: 1}
      grid:
        type: object
        additionalProperties: false
        properties:
          hidden: {type: array, minItems: 1, items: {type: integer, minimum: 1}}
          depth: {type: array, minItems: 1, items: {type: integer, minimum: 1}}
          dropout:
            type: array
            minItems: 1
            items: {type: number, minimum: 0, exclusiveMaximum: 1}

  label:
    type: object
    additionalProperties: false
    required: [mc_passes, score, quantile]
    properties:
      mc_passes: {type: integer, minimum: 1, description: T stochastic forward passes (Eq. 3.2)}
      score: {enum: [thesis, bound], description: perturbation score used downstream}
      quantile:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        description: threshold = this quantile of the score on held-out babbling
      tolerance:
        type: integer
        minimum: 0
        description: label-report counts a label and a contact within this many steps as matched

  pam:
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
        type: array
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
        items: {type: integer, minimum: 1}
        description: widths of the dense layers between the fused features and the k logits
      sa_encoder: {enum: [gru, lstm, dense], description: encoder of the window's states/actions}
      augment:
        type: object
        additionalProperties: false
        description: training-time augmentation of the frames (dpm/pam/augment.py); absent = none
        properties:
          shift: {type: integer, minimum: 0, description: "pixels: each window moved by up to +-s"}
          brightness: {type: number, minimum: 0, maximum: 1, description: grayscale gain and offset}
          depth_noise: {type: number, minimum: 0, description: "std on the depth's [0, 1] scale"}
      sa_hidden: {type: integer, minimum: 1, description: width of the SA encoder's features}
      plan_steps:
        type: integer
        minimum: 1
        description: >-
          m: the SA encoder reads s_t and the plan a_t..a_t+m-1 (the episode's next actions,
          zeros past its end; thesis ch. 5), 28 + 7m values a step; absent = 1, the thesis'
          [s_t, a_t]. Recorded in the model header only when > 1
      patience:
        type: integer
        minimum: 1
        description: early stopping after this many epochs without a lower bar1_cw val loss
      mode:
        enum: [window, sequence]
        description: window = the thesis' protocol (j+1 frames per sample); sequence = one pass
          over chunks scores every step (state sees the whole chunk)
      sequence_length: {type: integer, minimum: 2, description: chunk length in sequence mode}
      precision:
        enum: [auto, bf16, fp32]
        description: >-
          auto = bf16 where the hardware computes it natively (avx512_bf16 / AMX, a bf16 GPU),
          fp32 elsewhere; bf16 = autocast for convs and linears (emulated, 8-12x slower, on a
          CPU without bf16); recorded in the model's numerics
      implementation:
        enum: [fast, plain]
        description: >-
          fast = the CPU fast path (dpm/pam/fast/) where it runs, plain = the plain cells
          everywhere; recorded in the model, so evaluation, saliency and the stream follow it

  evaluate:
    type: object
    additionalProperties: false
    properties:
      saliency_config:
        type: string
        description: configuration whose gradient saliency maps Fig. 4.8 draws; must be one of
          pam.grid's (checked by dpm.config.validate_config); the grid's first if absent
      saliency_horizon:
        type: integer
        minimum: 1
        description: the predictor p_t+h whose saliency Fig. 4.8 shows (thesis p_t+5)
      batch_size:
        type: integer
        minimum: 1
        description: samples per inference batch in dpm evaluate (memory only, not results)
      bootstrap:
        type: object
        additionalProperties: false
        description: 95 % intervals of every rate; episodes resampled with replacement, seeded
          by derive_seed(seed, "bootstrap", scenario, split), the protocol's threshold fixed
        properties:
          samples: {type: integer, minimum: 1, description: bootstrap replicates}
          level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: coverage}
      lead_quiet:
        type: integer
        minimum: 2
        description: contact-free steps before an onset; a firing whose target lies there, more
          than lead_tolerance steps early, is a false alarm (lead_times.csv, Fig. 4.11)
      lead_tolerance:
        type: integer
        minimum: 0
        description: steps a firing's target may precede the onset and still count (timing slack)
      video_fps:
        type: number
        exclusiveMinimum: 0
        maximum: 60
        description: playback frames per second of the test-episode videos (dpm video, one
          frame a control step); the simulation's 5 Hz (real time) if absent

  hri:
    type: object
    additionalProperties: false
    description: the human-robot interaction experiment (thesis §4.2); dpm/hri
    required: [subjects, folds, steps, resolution, grid, feint_fraction, divergence_steps,
      state_noise, force_range, contact, people, timing, heldout, heldout_steps]
    properties:
      subjects: {type: integer, minimum: 3, description: "simulated subjects (thesis 13)"}
      folds:
        type: object
        additionalProperties: false
        required: [train, val, test]
        description: leave-subjects-out fold sizes; they add up to `subjects` (thesis 9/1/3)
        properties:
          train: {type: integer, minimum: 1}
          val: {type: integer, minimum: 1}
          test: {type: integer, minimum: 1}
      rotate: {type: integer, minimum: 0, description: "rotating folds, turn by r test folds"}
      steps: {type: integer, minimum: 60, description: "control steps (5 Hz) per subject session"}
      resolution: {type: integer, minimum: 16, maximum: 256, description: "camera R = C, pixels"}
      grid:
        type: object
        additionalProperties: false
        required: [cells, conditioning, modalities]
        description: PAM configurations trained on the HRI data (Tables 4.7 / 4.8)
        properties:
          cells: {type: array, minItems: 1, uniqueItems: true, items: {enum: [ConvLSTM, ConvGRU]}}
          conditioning:
            {type: array, minItems: 1, uniqueItems: true, items: {enum: [SA, none]}}
          modalities: {type: array, minItems: 1, uniqueItems: true, items: {enum: [D, F, DF]}}
      feint_fraction: {type: number, minimum: 0, maximum: 1, description: "thesis 0.4-0.5"}
      divergence_steps:
        type: array
        minItems: 2
        maxItems: 2
        items: {type: integer, minimum: 1}
        description: a feint leaves its touch's plan this many control steps before contact
      state_noise: {type: number, minimum: 0, description: "std of Gaussian state noise"}
      force_range:
        &range {type: array, minItems: 2, maxItems: 2, items: {type: number, minimum: 0}}
      # force_range (N): every touch's peak contact force lies inside (tests/test_hri.py)
      contact:
        type: object
        additionalProperties: false
        required: [solref, solimp, palm_stiffness]
        description: the palm's soft contact (MuJoCo solref / solimp) and its spring
        properties:
          palm_stiffness: {type: number, exclusiveMinimum: 0, description: "N/m"}
          solref: {type: array, minItems: 2, maxItems: 2, items: {type: number}}
          solimp: {type: array, minItems: 3, maxItems: 5, items: {type: number}}
      people:
        type: object
        additionalProperties: false
        required: [stature, arm_ratio, leg_ratio, girth, walk_speed, sector, sector_width,
          right_handed, reach_s, push_depth, grey, skin]
        description: per-subject ranges, drawn uniformly (dpm/hri/subjects.py)
        properties:
          stature: {<<: *range, description: "m"}
          arm_ratio: {<<: *range, description: "shoulder-to-palm length / stature"}
          leg_ratio: {<<: *range, description: "hip height / stature"}
          girth: {<<: *range, description: "torso radius, m"}
          walk_speed: {<<: *range, description: "m/s"}
          sector:
            type: array
            minItems: 2
            maxItems: 2
            items: {type: number}
            description: "deg: azimuth range of the centres of subjects' approach sectors"
          sector_width: {type: number, minimum: 0, maximum: 180, description: "deg"}
          right_handed: {type: number, minimum: 0, maximum: 1}
          reach_s: {<<: *range, description: "s, reach duration"}
          push_depth: {<<: *range, description: "m, planned press into the arm"}
          grey: {<<: *range, description: "clothing grey levels, 0-1"}
          skin: {<<: *range, description: "skin grey level, 0-1"}
      timing:
        type: object
        additionalProperties: false
        required: [idle_s, walk_m, hold_s, wait_s]
        properties:
          idle_s: {<<: *range, description: "s, idle before walking in"}
          walk_m: {<<: *range, description: "m, walking distance in and out"}
          hold_s: {<<: *range, description: "s, a touch's hold"}
          wait_s: {<<: *range, description: "s, waiting after walking away"}
      heldout:
        type: object
        minProperties: 1
        description: "beyond the thesis: kind name -> the hri.people ranges it replaces"
        propertyNames: {pattern: "^[a-z][a-z_]*$"}
        additionalProperties:
          type: object
          minProperties: 1
          additionalProperties: false
          properties:
            stature: *range
            girth: *range
            walk_speed: *range
            sector: {type: array, minItems: 2, maxItems: 2, items: {type: number}}
            reach_s: *range
            push_depth: *range
            grey: *range
            skin: *range
      heldout_steps: {type: integer, minimum: 60, description: "control steps per held-out session"}
      curve:
        type: object
        additionalProperties: false
        description: the learning curve over people and minutes (dpm/hri/curve.py), built on
          request (tables/hri_curve.csv, figures/hri_curve.png)
        required: [configs, subjects, steps, long, samples, max_epochs]
        properties:
          configs:
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: string, pattern: "^(Conv(LSTM|GRU)(-SA)?-(D|F|DF)|SA-only)$"}
          subjects:
            type: array
            minItems: 1
            uniqueItems: true
            items: {type: integer, minimum: 1}
            description: training subjects at `steps` a session (beyond the train fold, extra
              subjects simulated for the curve alone)
          steps: {type: integer, minimum: 30, description: "control steps a session on that axis"}
          long:
            type: object
            additionalProperties: false
            required: [subjects, steps]
            description: the first `subjects` of the train fold, each session cut to each of `steps`
            properties:
              subjects: {type: integer, minimum: 1}
              steps: {type: array, minItems: 1, uniqueItems: true, items: {type: integer, minimum: 30}}
          samples: {type: integer, minimum: 1, description: "training samples each model sees"}
          max_epochs: {type: integer, minimum: 1}
      label:
        type: object
        additionalProperties: false
        description: keys of `label` the HRI labels use instead of the bar experiment's
        properties:
          quantile: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      pam:
        type: object
        additionalProperties: false
        description: keys of `pam` the HRI training uses instead of the bar experiment's
        properties:
          epochs: {type: integer, minimum: 1}
          lr: {type: number, exclusiveMinimum: 0}
          patience: {type: integer, minimum: 1}
          pos_weight: {type: number, exclusiveMinimum: 0}
          augment:
            type: object
            additionalProperties: false
            description: training-time augmentation of the frames (dpm/pam/augment.py); absent = none
            properties:
              shift: {type: integer, minimum: 0, description: "pixels: each window moved by up to +-s"}
              brightness: {type: number, minimum: 0, maximum: 1, description: grayscale gain and offset}
              depth_noise: {type: number, minimum: 0, description: "std on the depth's [0, 1] scale"}

  avoid:
    type: object
    additionalProperties: false
    description: the closed loop (thesis ch. 5, dpm/avoid); controllers compared on paired episodes
    required: [scenario, maneuvers, data, plan_steps, models, controllers, steps, test_scenarios,
               episodes, horizon,
               taus, max_cost, random_rates, candidates, fixed, bootstrap]
    properties:
      scenario: {type: string, description: "the scenario whose varied episodes train its PAMs"}
      maneuvers:
        type: object
        description: simulate.maneuvers of its varied training episodes (same keys)
      data:
        type: object
        additionalProperties: false
        required: [train, val, test]
        description: varied episodes of avoid.scenario per split (its PAMs' data)
        properties:
          train: {type: integer, minimum: 1}
          val: {type: integer, minimum: 1}
          test: {type: integer, minimum: 1}
      branches:
        type: object
        additionalProperties: false
        required: [episodes, rate]
        description: counterfactual branches (dpm avoid-branch), added to the PAMs' training data
        properties:
          episodes: {type: integer, minimum: 1, description: "varied episodes that branch"}
          rate: {type: number, exclusiveMinimum: 0, maximum: 1, description: "branch points a step"}
      plan_steps: {type: integer, minimum: 1, maximum: 50, description: "m of the plan model"}
      models:
        type: object
        additionalProperties: false
        required: [vision, sa, plan]
        description: the PAM configuration of each learned controller (vision one without SA)
        properties:
          vision: {type: string, pattern: "^Conv(LSTM|GRU)-(D|F|DF)$"}
          sa: {type: string, pattern: "^Conv(LSTM|GRU)-SA-(D|F|DF)$|^SA-only$"}
          plan: {type: string, pattern: "^Conv(LSTM|GRU)-SA-(D|F|DF)$|^SA-only$"}
      controllers:
        type: array
        minItems: 1
        uniqueItems: true
        items: {enum: [none, reactive, random, vision, sa, plan, oracle]}
      steps: {type: integer, minimum: 20, description: control steps of a closed-loop episode}
      test_scenarios:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: string}
        description: the scenarios whose closed-loop test episodes are scored
      episodes:
        type: object
        additionalProperties: false
        required: [val, test]
        properties:
          val: {type: integer, minimum: 1, description: "validation episodes (avoid.scenario)"}
          test: {type: integer, minimum: 1, description: "test episodes of each test scenario"}
      horizon: {type: integer, minimum: 1, description: "h: risk = max(p_t+1 .. p_t+h)"}
      taus:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, maximum: 1}
        description: risk thresholds swept on validation
      max_cost: {type: number, minimum: 0, maximum: 1, description: "task cost allowed when tau is chosen"}
      random_rates:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, maximum: 1}
      candidates:
        type: object
        additionalProperties: false
        minProperties: 1
        description: maneuver kind -> duration (control steps) of the candidates offered
        properties:
          hold: {type: integer, minimum: 1}
          retract: {type: integer, minimum: 0}
          reverse: {type: integer, minimum: 1}
      fixed:
        type: object
        additionalProperties: false
        required: [kind, duration]
        properties:
          kind: {enum: [hold, retract, reverse]}
          duration: {type: integer, minimum: 0}
      bootstrap:
        type: object
        additionalProperties: false
        required: [samples, level]
        properties:
          samples: {type: integer, minimum: 1}
          level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
