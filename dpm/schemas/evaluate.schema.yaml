$schema: "https://json-schema.org/draft/2020-12/schema"
# The config's `evaluate` section (config.schema.yaml names every section).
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
