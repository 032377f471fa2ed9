# dpm: Deep Predictive Models of physical perturbations. This file is only an index: the
# default config, the helpers (common.smk), the stage rule files (the HRI, learning-curve and
# closed-loop variants of the shared stages after the stages), and the target rule. See
# docs/architecture.md.


configfile: "config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/babble.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/ddm.smk"
include: "workflow/rules/label.smk"
include: "workflow/rules/pam.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/hri.smk"
include: "workflow/rules/hri_curve.smk"
include: "workflow/rules/render.smk"
include: "workflow/rules/video.smk"
include: "workflow/rules/avoid.smk"


rule all:
    default_target: True
    input:
        PLAN.targets(),
