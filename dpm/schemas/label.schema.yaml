$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `label` section (config.schema.yaml names every section).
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
