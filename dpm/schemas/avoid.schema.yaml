$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `avoid` section (config.schema.yaml names every section).
type: object
additionalProperties: false
description: the closed loop (thesis ch. 5, dpm/avoid); controllers compared on paired episodes
required: [scenario, maneuvers, data, models, controllers, steps, test_scenarios,
           episodes, horizon,
           taus, max_cost, random_rates, candidates, fixed, bootstrap]
properties:
  scenario:
    type: string
    description: >-
      the closed loop's development scenario: its validation runs choose every setting, its
      varied episodes score the PAMs (tables/avoid_models.csv); its PAMs train on it unless
      avoid.train_scenarios says otherwise
  train_scenarios:
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: string}
    description: >-
      the scenarios whose varied episodes and branches train its PAMs, avoid.data and
      avoid.branches (and avoid.dagger's branches) per scenario (absent: avoid.scenario alone)
  maneuvers:
    type: object
    description: simulate.maneuvers of its varied training episodes (same keys)
  data:
    type: object
    additionalProperties: false
    required: [train, val, test]
    description: varied episodes per split of each training scenario (its PAMs' data)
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
  dagger:
    type: object
    additionalProperties: false
    required: [rounds, episodes, rate]
    description: DAgger-style rounds of the plan model (dpm avoid-branch --model, dpm
      avoid-keep) - branches from the last round's plan controller's closed-loop episodes,
      added to its training data; a round is kept only where its validation improves
    properties:
      rounds: {type: integer, minimum: 1, maximum: 5}
      episodes: {type: integer, minimum: 1, description: "closed-loop episodes that branch"}
      rate: {type: number, exclusiveMinimum: 0, maximum: 1, description: "branch points a step"}
      warm_start:
        type: boolean
        default: false
        description: >-
          round r's plan model continues from round r-1's weights and normalisation (dpm
          train-pam --init) instead of training from a fresh initialisation
  pam:
    type: object
    additionalProperties: false
    description: each role's keys of `pam` its training uses instead of the bar experiment's
      (a role overlay, as hri.pam); the plan model's pam.plan_steps m is set here
    properties:
      vision: &overlay
        type: object
        additionalProperties: false
        properties:
          plan_steps: {type: integer, minimum: 1, maximum: 50}
          epochs: {type: integer, minimum: 1}
          lr: {type: number, exclusiveMinimum: 0}
          patience: {type: integer, minimum: 1}
          pos_weight: {type: number, exclusiveMinimum: 0}
          visual_norm: {enum: [none, batch]}
      sa: *overlay
      plan: *overlay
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
    items: {enum: [none, reactive, random, ssm, vision, sa, plan, oracle]}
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
      test_of:
        type: object
        additionalProperties: {type: integer, minimum: 1}
        description: test episodes of a scenario where it has its own count (slug -> episodes)
  test_seed:
    type: integer
    minimum: 0
    description: a study's own namespace of test episodes (derive_seed(seed, "avoid", "study",
      test_seed, scenario, e)); absent, the development test episodes
  study:
    type: object
    additionalProperties: false
    required: [val, test]
    description: the episodes a study's claims need (its power calculation, docs/results.md);
      a config below them is refused naming the key
    properties:
      val: {type: integer, minimum: 1}
      test: {type: integer, minimum: 1}
      test_of: {type: object, additionalProperties: {type: integer, minimum: 1}}
  rule:
    enum: [first_safe, cost_aware]
    default: first_safe
    description: the oracle's and sa / plan controllers' choice (dpm/avoid/controllers.py);
      cost_aware sweeps avoid.lambdas on validation instead of taus
  stream:
    enum: [carried, window]
    default: carried
    description: how a learned controller's PAM reads the episode (dpm/pam/windowed.py);
      carried, the recurrent state through the whole episode; window, a fresh window of j+1
      frames every step, as trained
  lambdas:
    type: array
    minItems: 1
    items: {type: number, minimum: 0, maximum: 1}
    description: the cost-aware rule's lambda (the share of the episode a contact is worth)
  ssm_distances:
    type: array
    minItems: 1
    items: {type: number, exclusiveMinimum: 0, maximum: 1}
    description: speed and separation monitoring's d (m) swept on validation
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
    description: maneuver kind -> duration (control steps) of the candidates offered; wait,
      scale and lift offer one candidate per item (dpm/avoid/plans.py)
    properties:
      hold: {type: integer, minimum: 1, maximum: 200}
      retract: {type: integer, minimum: 0, maximum: 200}
      reverse: {type: integer, minimum: 1, maximum: 200}
      wait:
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 1, maximum: 200}
        description: hold d steps, then carry on (one plan each d)
      scale:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: array
          minItems: 2
          maxItems: 2
          prefixItems: [{type: number, minimum: 0, maximum: 2}, {type: integer, minimum: 1, maximum: 200}]
        description: "[r, d]: the task's clock at rate r for d steps (r < 1 slowed, 0 paused;
          1 < r <= 2 a catch-up while behind schedule)"
      lift:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: array
          minItems: 2
          maxItems: 2
          prefixItems: [{type: number, exclusiveMinimum: 0, maximum: 1}, {type: integer, minimum: 0, maximum: 200}]
        description: "[f, d]: a retract f of the way to the retract pose, held d steps"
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
