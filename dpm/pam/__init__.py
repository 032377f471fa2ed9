"""The Perceptual Anticipation Model, PAM (thesis §3.2): stage `dpm train-pam` and its model.

The model a researcher reads and changes: cells.py (Eq. 3.6 / 3.7, the only place they are
written), model.py (Fig. 3.5 and Eq. 3.5, with the one branch to the fast path), loss.py (Eq.
3.8), data.py (samples), train.py (the training loop), inference.py (prediction, saliency,
streaming), stage.py (the stage's main). fast/ is the CPU acceleration behind the switch
`pam.implementation: fast | plain`.
"""
