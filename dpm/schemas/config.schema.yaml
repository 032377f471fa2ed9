$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  dpm configuration. One top-level section per stage, each in its own schema file beside this
  one (<section>.schema.yaml); every key is checked (type, range, enum) and unknown keys are
  refused. Each `dpm` subcommand gets the keys of its section it reads (dpm/stages.py), and the
  scenario definitions it needs.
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
  babble: {$ref: babble.schema.yaml}
  simulate: {$ref: simulate.schema.yaml}
  scenarios: {$ref: scenarios.schema.yaml}
  ddm: {$ref: ddm.schema.yaml}
  label: {$ref: label.schema.yaml}
  pam: {$ref: pam.schema.yaml}
  evaluate: {$ref: evaluate.schema.yaml}
  hri: {$ref: hri.schema.yaml}
  avoid: {$ref: avoid.schema.yaml}
