$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `scenarios` section (config.schema.yaml names every section).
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
