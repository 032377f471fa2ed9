"""The closed loop (thesis ch. 5, future work): the arm acts on what it anticipates.

`dpm avoid` (stage.py) runs closed-loop episodes of one controller (controllers.py) on one
scenario split, its PAMs trained on varied episodes and on the counterfactual branches of `dpm
avoid-branch` (branches.py); `dpm avoid-tau` and `dpm avoid-report` (report.py) choose tau on
validation and score every controller against the uncontrolled arm on the same episodes; `dpm
avoid-models` (models.py) scores its PAMs as the bar tables do; `dpm avoid-video` (video.py)
draws closed-loop test episodes. dpm/stages.py names each command's entry function, so each
stage's code hash covers its own code only.
"""
