$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `ddm` section (config.schema.yaml names every section).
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
