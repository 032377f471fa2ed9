"""dpm as a user installs it: a wheel built from the checkout, installed into a fresh venv and
run from a folder outside the checkout, so that only what the wheel ships is there (the config
schema, the arm's MJCF, the native kernels' sources: package data).

The fresh venv gets its dependencies (torch, mujoco, ...) from the test's own environment by one
.pth line, not a second install of several hundred MB; `.pth` files inside that folder are not
processed, so the checkout's editable dpm stays out of reach and `import dpm` finds the wheel's.
"""

from __future__ import annotations

import json
import os
import site
import subprocess
import sys
import venv
from pathlib import Path

import numpy as np
import pytest
from test_predict import _model, _recording
from workflow_helpers import copy_project

from dpm.io import load_npz
from dpm.pam.inference import load_model, predict

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The `dpm` console script of a fresh venv holding the wheel built from the checkout."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = copy_project(tmp / "source")  # a build writes into its source tree
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
        + ["-w", str(tmp / "dist"), str(source)],
        capture_output=True,
        text=True,
        env=_outside(),
    )
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("dpm-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q"]
        + ["--no-deps", "--no-index", str(wheel)],
        capture_output=True,
        text=True,
        env=_outside(),
    )
    assert install.returncode == 0, install.stderr[-3000:]
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
        env=_outside(),
    ).stdout.strip()
    (Path(purelib) / "dependencies.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    return env_dir / "bin" / "dpm"


def _outside() -> dict[str, str]:
    """The environment without the checkout on PYTHONPATH (the tests' end-to-end runs set it)."""
    return {**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, "MUJOCO_GL": "egl"}


def _run(dpm: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = _outside()
    return subprocess.run([str(dpm), *args], cwd=cwd, env=env, capture_output=True, text=True)


def test_the_wheel_is_imported_not_the_checkout(installed, tmp_path) -> None:
    python = installed.parent / "python"
    out = subprocess.run(
        [str(python), "-c", "import dpm, dpm.config as c; print(dpm.__file__, c.SCHEMA_PATH)"],
        cwd=tmp_path,
        env=_outside(),
        capture_output=True,
        text=True,
    )
    module, schema = out.stdout.split()
    assert not Path(module).is_relative_to(ROOT), module
    assert Path(schema).is_file() and not Path(schema).is_relative_to(ROOT)


def test_help_lists_every_stage(installed, tmp_path) -> None:
    res = _run(installed, tmp_path, "--help")
    assert res.returncode == 0, res.stderr
    for command in ("babble", "simulate", "train-pam", "evaluate", "predict", "hri-curve"):
        assert command in res.stdout


def test_a_stage_refuses_a_bad_config_in_one_line(installed, tmp_path) -> None:
    params = {"steps": -5, "mu": 0.1, "sigma": 0.05, "sampler": "gaussian", "val_fraction": 0.1}
    params["range"] = 0.7
    out = tmp_path / "babble.npz"
    res = _run(
        installed,
        tmp_path,
        *("babble", "--params", json.dumps(params), "--seed", "0", "--out", str(out)),
        *("--fig-coverage", str(tmp_path / "c.png"), "--fig-end-effector", str(tmp_path / "e.png")),
    )
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert "babble.steps" in lines[0]
    assert not out.exists()


def test_predict_on_a_small_recording(installed, tmp_path) -> None:
    model_path, data_path = _model(tmp_path), _recording(tmp_path)
    out = tmp_path / "p.npz"
    given = ("predict", "--model", model_path, "--data", data_path)
    res = _run(installed, tmp_path, *given)
    assert res.returncode == 2 and "--out" in res.stderr  # argparse: the missing option named
    res = _run(installed, tmp_path, *given, "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    model, header = load_model(model_path)
    expected = predict(model, header, load_npz(data_path))["prob"]
    np.testing.assert_array_equal(load_npz(str(out))["prob"], expected)
    prov = json.loads(Path(f"{out}.prov.json").read_text())
    assert prov["stage"] == "predict"
