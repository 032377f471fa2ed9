$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `hri` section (config.schema.yaml names every section).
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
  arm_grey:
    type: [number, "null"]
    minimum: 0
    maximum: 1
    default: 0.95
    description: grey level of the arm's links in the HRI scene, apart from `people.skin` and
      `people.grey` so links, skin and clothing differ in grayscale; null keeps the bar
      experiment's orange (luma 0.735, inside the skin and clothing ranges)
  rotate: {type: integer, minimum: 0, description: "rotating folds, turn by r test folds"}
  steps: {type: integer, minimum: 60, description: "control steps (5 Hz) per subject session"}
  resolution: {type: integer, minimum: 16, maximum: 256, description: "camera R = C, pixels"}
  camera:
    type: object
    additionalProperties: false
    required: [eye, target, fovy]
    description: the HRI camera (thesis §4.2, Fig. 4.7-4.8), the robot's own view of the space in
      front of it where people approach and touch; world metres (the arm's base at the origin,
      its right arm working at x 0.2-0.85 m, y -1.0 to -0.4 m); the bar experiment keeps its own
    default: {eye: [0.4, 0.4, 1.6], target: [0.5, -1.0, 1.05], fovy: 31.0}
    properties:
      eye: {type: array, minItems: 3, maxItems: 3, items: {type: number}, description: "m"}
      target: {type: array, minItems: 3, maxItems: 3, items: {type: number}, description: "m"}
      fovy: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 180, description: "deg"}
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
  baselines:
    type: array
    uniqueItems: true
    items: {enum: [SA-only]}
    default: []
    description: models trained and scored beside the grid, named as pam.baselines; SA-only,
      the PAM without frames, is the floor a vision model must beat (docs/architecture.md,
      Ceilings and floors)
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
