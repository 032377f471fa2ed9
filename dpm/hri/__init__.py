"""The human-robot interaction experiment (thesis §4.2, Tables 4.7-4.10) in simulation:
simulated subjects who walk up to the moving arm and touch it or feint, leave-subjects-out
folds; the shared stages (`dpm label`, `dpm train-pam`, `dpm evaluate`) read its split files
unchanged.

Each `dpm hri-*` command's entry function is named in dpm/stages.py: simulate-hri in stage.py,
the folds in folds.py, the tables and figures in tables.py and figures.py, the learning curve in
curve.py.
"""
