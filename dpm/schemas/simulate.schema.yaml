$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `simulate` section (config.schema.yaml names every section).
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
