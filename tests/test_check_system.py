"""envs/check_system.py: what `make install` needs from the system, and the command to fix it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[1] / "envs" / "check_system.py"


@pytest.fixture
def check():
    spec = importlib.util.spec_from_file_location("check_system", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fail(entries, package):
    return [(w, p, (lambda: False) if p == package else probe) for w, p, probe in entries]


def test_this_machine_has_everything(check, capsys):
    assert check.main() == 0
    assert capsys.readouterr().out.splitlines()[-1].endswith("everything dpm needs")


def test_a_missing_library_ends_with_the_apt_command(check, capsys, monkeypatch):
    monkeypatch.setattr(
        check, "REQUIRED", _fail(_fail(check.REQUIRED, "libegl1"), "libgl1-mesa-dri")
    )
    monkeypatch.setattr(check.shutil, "which", lambda name: f"/usr/bin/{name}")
    assert check.main() == 1
    out = capsys.readouterr()
    assert "MISSING  libEGL.so.1" in out.out
    last = out.err.strip().splitlines()[-1]
    assert last.endswith("apt-get install -y libegl1 libgl1-mesa-dri"), last


def test_a_missing_compiler_is_only_a_warning(check, capsys, monkeypatch):
    monkeypatch.setattr(check, "OPTIONAL", _fail(check.OPTIONAL, "gcc"))
    assert check.main() == 0
    assert "warning  a C compiler" in capsys.readouterr().out


def test_without_apt_the_fix_names_the_packages_and_conda(check, monkeypatch):
    monkeypatch.setattr(check.shutil, "which", lambda name: None)
    fix = check.fix_command(["python3.11"])
    assert "python3.11" in fix and fix.endswith("conda env create -f envs/dpm.yaml")
