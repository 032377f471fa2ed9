"""Self-supervised perturbation labels (thesis Eq. 3.2-3.4): `score` holds the math, `stage` runs
`dpm label-threshold` (once) and `dpm label` (one split), `report` runs `dpm label-report`
(labels vs. the simulator's contact).
"""
