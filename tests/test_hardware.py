"""dpm.hardware: the precision follows what the machine computes natively (CPU flags injected),
and every stage that runs a PAM records and says which precision ran."""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest
import torch

from dpm import hardware
from dpm.cli import main as cli_main
from dpm.io import load_safetensors
from dpm.pam.inference import load_model, predict, run_precision
from dpm.pam.synthetic import synthetic_episodes
from tests.test_pam_train import PARAMS, _argv

AVX2 = {"fpu", "sse4_2", "avx", "avx2", "fma"}
ZEN4 = AVX2 | {"avx512f", "avx512_bf16"}
SAPPHIRE_RAPIDS = AVX2 | {"avx512f", "avx512_bf16", "amx_bf16", "amx_tile"}


@pytest.fixture
def uncapped(monkeypatch):
    for name in ("ONEDNN_MAX_CPU_ISA", "DNNL_MAX_CPU_ISA"):
        monkeypatch.delenv(name, raising=False)


def test_auto_picks_bf16_only_with_bf16_instructions(uncapped) -> None:
    assert hardware.choose("auto", flags=AVX2).precision == "fp32"
    assert "no bf16 instructions" in hardware.choose("auto", flags=AVX2).reason
    for flags in (ZEN4, SAPPHIRE_RAPIDS):
        chosen = hardware.choose("auto", flags=flags)
        assert chosen.precision == "bf16" and "avx512_bf16" in chosen.reason
    assert hardware.choose("fp32", flags=SAPPHIRE_RAPIDS).precision == "fp32"


def test_the_isa_cap_takes_bf16_away(monkeypatch) -> None:
    """Under ONEDNN_MAX_CPU_ISA=AVX2 (bench --isa avx2) a bf16 CPU is treated as an AVX2 one;
    a cap at or above avx512_core_bf16 leaves it native."""
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", "AVX2")
    chosen = hardware.choose("auto", flags=SAPPHIRE_RAPIDS)
    assert chosen.precision == "fp32" and "capped at avx2" in chosen.reason
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", "AVX512_CORE_BF16")
    assert hardware.choose("auto", flags=SAPPHIRE_RAPIDS).precision == "bf16"
    assert hardware.cap_env("avx2")["ONEDNN_MAX_CPU_ISA"] == "AVX2"
    with pytest.raises(ValueError, match="avx2"):
        hardware.cap_env("sse2")


def test_bf16_asked_for_without_the_instructions_runs_and_warns(uncapped) -> None:
    chosen = hardware.choose("bf16", flags=AVX2)
    assert chosen.precision == "bf16" and chosen.slow
    assert hardware.EMULATED_SLOWDOWN in chosen.reason and "auto" in chosen.reason
    assert not hardware.choose("bf16", flags=ZEN4).slow
    with pytest.raises(ValueError, match="fp16"):
        hardware.choose("fp16")


def test_a_bf16_model_runs_fp32_where_bf16_is_not_native(uncapped) -> None:
    assert hardware.for_inference("bf16", flags=SAPPHIRE_RAPIDS).precision == "bf16"
    chosen = hardware.for_inference("bf16", flags=AVX2)
    assert chosen.precision == "fp32" and "trained in bf16, run in fp32" in chosen.reason
    assert hardware.for_inference("fp32", flags=SAPPHIRE_RAPIDS).precision == "fp32"


def _train(tmp_path, monkeypatch, flags: set[str], precision: str) -> tuple[dict, dict]:
    monkeypatch.setattr(hardware, "cpu_flags", lambda: frozenset(flags))
    out = str(tmp_path / f"{precision}.safetensors")
    assert cli_main(_argv(tmp_path, out, params={**PARAMS, "precision": precision})) == 0
    _, header = load_safetensors(out)
    return header, json.loads(open(out + ".prov.json").read())


def test_the_header_and_sidecar_record_the_choice(tmp_path, monkeypatch, uncapped, capsys):
    header, prov = _train(tmp_path, monkeypatch, AVX2, "auto")
    assert header["precision"] == header["numerics"]["precision"] == "fp32"
    assert prov["numerics"] == header["numerics"]
    assert "no bf16 instructions" in prov["numerics"]["precision_reason"]
    assert prov["params"]["precision"] == "auto"  # the request stays the stage's param
    assert "precision fp32: auto: the CPU has no bf16" in capsys.readouterr().err
    header, prov = _train(tmp_path, monkeypatch, ZEN4, "auto")
    assert header["precision"] == prov["numerics"]["precision"] == "bf16"


def test_a_bf16_request_without_the_instructions_logs_the_slowdown(
    tmp_path, monkeypatch, uncapped, capsys
) -> None:
    header, _ = _train(tmp_path, monkeypatch, AVX2, "bf16")
    assert header["precision"] == "bf16"
    err = capsys.readouterr().err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert "emulated" in line and hardware.EMULATED_SLOWDOWN in line


def test_a_precision_outside_the_three_is_refused_naming_the_key(tmp_path, capsys) -> None:
    out = str(tmp_path / "m.safetensors")
    assert cli_main(_argv(tmp_path, out, params={**PARAMS, "precision": "fp16"})) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pam.precision" in err[0]
    assert not (tmp_path / "m.safetensors").exists()


def test_evaluating_a_bf16_model_without_bf16_runs_fp32_and_says_so(
    tmp_path, monkeypatch, uncapped, capsys
) -> None:
    """The same bytes as the model run in fp32, and one line that says why; where bf16 is
    native the model runs in bf16 (other rounding)."""
    header, _ = _train(tmp_path, monkeypatch, ZEN4, "bf16")
    path = str(tmp_path / "bf16.safetensors")
    data, _ = synthetic_episodes(1, 30, 16, seed=3)
    torch.set_num_threads(1)
    model, header = load_model(path)
    native = predict(model, header, data)["prob"]
    monkeypatch.setattr(hardware, "cpu_flags", lambda: frozenset(AVX2))
    capsys.readouterr()
    model, header = load_model(path)
    chosen = run_precision(header, "cpu", where=path)  # what a stage decides, once
    assert chosen.precision == "fp32" and "trained in bf16, run in fp32" in capsys.readouterr().err
    fallback = predict(model, header, data, precision=chosen.precision)["prob"]
    as_fp32 = predict(model, {**header, "precision": "fp32"}, data)["prob"]
    np.testing.assert_array_equal(fallback, as_fp32)
    assert not np.array_equal(fallback, native)


def test_audit_names_a_precision_difference() -> None:
    from dpm.audit import _numerics_difference

    base = {"implementation": "fast", "precision": "bf16", "precision_reason": "auto: a"}
    rerun = {**base, "precision": "fp32", "precision_reason": "auto: the CPU has no bf16"}
    why = _numerics_difference({"numerics": base}, {"numerics": rerun})
    assert "precision bf16 -> fp32 (here: auto: the CPU has no bf16)" in why
    assert _numerics_difference({"numerics": base}, {"numerics": dict(base)}) == ""


def test_audit_reproduce_under_the_cap_names_the_precision(tmp_path, monkeypatch, uncapped):
    """Trained with auto where bf16 is native, reproduced under the AVX2 cap: the rerun ran
    fp32, and `dpm audit --reproduce` says that is why the bytes differ."""
    from dpm import audit

    if not hardware.native_bf16()[0]:
        pytest.skip("needs a CPU with bf16 instructions (avx512_bf16 or amx_bf16)")
    monkeypatch.chdir(tmp_path)
    argv = [a.replace(f"{tmp_path}/", "") for a in _argv(tmp_path, "m.safetensors")]
    monkeypatch.setattr(sys, "argv", ["dpm", *argv])
    assert cli_main(argv) == 0
    for name, value in hardware.cap_env("avx2").items():
        monkeypatch.setenv(name, value)
    (problem,) = audit.reproduce("m.safetensors")
    assert "precision bf16 -> fp32" in problem and "capped at avx2" in problem


def test_a_capped_benchmark_says_so_first(tmp_path) -> None:
    """`python -m bench.speed --isa avx2` re-runs itself under the cap and its first line names
    the ISA, the cap and the precision auto picks (fp32: bf16 is not native under the cap)."""
    import subprocess

    cmd = [sys.executable, "-m", "bench.speed", "--isa", "avx2", "--resolution", "8"]
    cmd += ["--channels", "2", "--dense", "4", "--sa-hidden", "2", "--batch-size", "8"]
    cmd += ["--rounds", "1", "--steps", "30"]
    env = {k: v for k, v in os.environ.items() if k not in hardware.CAPS["avx2"]}
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    first = run.stdout.splitlines()[0]
    assert first.startswith("ISA: ATen AVX2, capped: oneDNN avx2")
    assert "precision auto -> fp32" in first
    assert "fast auto (the default)" in run.stdout
