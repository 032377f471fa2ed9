$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `babble` section (config.schema.yaml names every section).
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
