"""dpm.memory: with freed blocks kept in glibc's heap, a PAM training step stops faulting in
fresh pages (the 4-5 % of a quick step it was measured to cost)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

# Quick-profile ConvLSTM training steps on synthetic episodes; prints the page faults a step
# takes after warm-up, the median of 9 (the heap still grows now and then); argv[1] == "1":
# with dpm.memory's setting.
STEPS = """
import resource, sys
import numpy as np, torch
from dpm.memory import keep_freed_memory
from dpm.pam.data import Samples, normalisation
from dpm.hardware import choose
from dpm.pam.model import PAM, precision
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.loss import weighted_bce
from dpm.pam.train import model_config, settings
if sys.argv[1] == "1":
    assert keep_freed_memory()
torch.set_num_threads(1)
data, labels = synthetic_episodes(2, 40, 32, seed=0)
samples = Samples(data, labels, "D", 9, 10, normalisation(data))
p = settings({"window": 9, "horizons": 10, "channels": [16, 32, 32], "dense": [128],
              "sa_hidden": 32})
model = PAM(model_config(p, "ConvLSTM", "SA", "D", 32))
opt = torch.optim.Adam(model.parameters(), 1e-3)
rng = np.random.default_rng(0)
def step():
    f, sa, y = (torch.from_numpy(a) for a in samples.batch(rng.choice(len(samples), 32)))
    with precision(choose("auto").precision):  # as training runs here
        loss = weighted_bce(model(f, sa), y, 3.0)
    opt.zero_grad()
    loss.backward()
    opt.step()
for _ in range(3):
    step()
faults = []
for _ in range(9):
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    step()
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
print(sorted(faults)[4])
"""


def _faults_per_step(keep: bool) -> float:
    # glibc's default adapts its thresholds as the process runs, so how often it faults
    # varies (a median of 300-10000 a step was measured); trimming every freed top makes the
    # control fault on every step, and keep_freed_memory's mallopt must override it
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "0"}
    cmd = [sys.executable, "-c", STEPS, "1" if keep else "0"]
    return float(subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout)


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="a glibc malloc setting")
def test_kept_memory_spares_a_training_step_its_page_faults() -> None:
    control, kept = _faults_per_step(False), _faults_per_step(True)
    assert control > 1000  # the measurement sees the faults (a step touches ~40 MB)
    assert kept < 100  # measured 0-3
