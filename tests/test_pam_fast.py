"""The fast path (dpm/pam/fast/) held to the plain model (dpm/pam/model.py + cells.py).

For every configuration of the grid, the same weights give the same logits and the same
gradient for every parameter and every input, in fp32 to float rounding and under bf16 autocast
to bf16 rounding; the plain cells are themselves checked against Eq. 3.6 / 3.7 by hand
(tests/test_pam_cells.py). A cell the registry does not know, or whose code changed, runs plain.
"""

from __future__ import annotations

import importlib.util
import inspect
import subprocess
import sys

import pytest
import torch

from dpm.hardware import choose
from dpm.pam import cells
from dpm.pam.fast import kernels, registry
from dpm.pam.model import PAM, PAMConfig, parse_name

pytestmark = pytest.mark.skipif(kernels.library() is None, reason="no C compiler")

GRID = [
    f"{cell}-{cond}{mod}"
    for cell in ("ConvLSTM", "ConvGRU")
    for cond in ("SA-", "")
    for mod in ("D", "F", "DF")
]
# fp32: the two paths sum in other orders (batched / GEMM convs, fused gates): relative errors
# measured up to ~1e-6 on these shapes.
FP32_RTOL, FP32_ATOL = 1e-4, 1e-6
# bf16: the error of the fast path under autocast against the fp64 plain model, relative (L2),
# at most BF16_FACTOR times the plain model's own error under autocast, or BF16_FLOOR.
BF16_FACTOR, BF16_FLOOR = 1.5, 0.01


def _pair(name: str, window: int = 4) -> tuple[PAM, PAM]:
    cell, cond, mod = parse_name(name)
    cfg = PAMConfig(
        cell=cell,
        conditioning=cond,
        modality=mod,
        resolution=16,
        window=window,
        horizons=3,
        channels=[8, 16],
        dense=[32],
        sa_hidden=8,
    )
    torch.manual_seed(0)
    fast = PAM(cfg, "fast")
    plain = PAM(cfg, "plain")
    plain.load_state_dict(fast.state_dict())
    assert fast.runs_fast() and not plain.runs_fast()
    return fast, plain


def _grads(model: PAM, frames, sa, bf16: bool, all_steps: bool = False):
    frames = frames.clone().requires_grad_()
    sa = None if model.sa is None else sa.clone().requires_grad_()
    model.zero_grad(set_to_none=True)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        logits = model(frames, sa, all_steps=all_steps)
    weights = torch.linspace(-1, 1, logits.numel()).view_as(logits)
    (logits * weights).sum().backward()
    named = {n: p.grad for n, p in model.named_parameters()}
    named["frames"] = frames.grad
    if sa is not None:
        named["sa"] = sa.grad
    return logits.detach(), named


def _inputs(model: PAM, batch: int = 8):
    cfg = model.cfg
    torch.manual_seed(1)
    frames = torch.rand(batch, cfg.window + 1, cfg.in_channels, cfg.resolution, cfg.resolution)
    sa = torch.randn(batch, cfg.window + 1, 35)
    return frames, sa


@pytest.mark.parametrize("name", GRID)
def test_fast_equals_plain_outputs_and_every_gradient_fp32(name: str) -> None:
    check_fast_equals_plain_fp32(name)


def check_fast_equals_plain_fp32(name: str) -> None:
    """The fast and the plain model with the same weights: logits and every gradient, fp32."""
    fast, plain = _pair(name)
    frames, sa = _inputs(fast)
    out_f, grad_f = _grads(fast, frames, sa, bf16=False)
    out_p, grad_p = _grads(plain, frames, sa, bf16=False)
    torch.testing.assert_close(out_f, out_p, rtol=FP32_RTOL, atol=FP32_ATOL)
    assert grad_f.keys() == grad_p.keys()
    for key, g in grad_p.items():
        assert grad_f[key] is not None, key
        scale = g.abs().max().item()
        torch.testing.assert_close(
            grad_f[key], g, rtol=FP32_RTOL, atol=FP32_ATOL * max(scale, 1.0), msg=key
        )


def _rel(a: torch.Tensor, ref: torch.Tensor) -> float:
    return float((a.double() - ref).norm() / ref.norm().clamp_min(1e-30))


@pytest.mark.parametrize("name", GRID)
def test_fast_bf16_is_within_bf16_rounding(name: str) -> None:
    """Under bf16 autocast the fast path is no further from the exact (fp64) model than the
    plain model under the same autocast is, outputs and every gradient."""
    fast, plain = _pair(name)
    frames, sa = _inputs(fast)
    out_f, grad_f = _grads(fast, frames, sa, bf16=True)
    out_b, grad_b = _grads(plain, frames, sa, bf16=True)
    exact = plain.double()
    out_x, grad_x = _grads(exact, frames.double(), sa.double(), bf16=False)
    pairs = [("logits", out_f, out_b, out_x)]
    pairs += [(k, grad_f[k], grad_b[k], g) for k, g in grad_x.items()]
    for key, got, plain_bf16, ref in pairs:
        bound = max(BF16_FACTOR * _rel(plain_bf16, ref), BF16_FLOOR)
        assert _rel(got, ref) <= bound, f"{key}: {_rel(got, ref):.4f} > {bound:.4f}"


@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvGRU-F"])
def test_sequence_mode_fast_equals_plain(name: str) -> None:
    """all_steps=True (sequence mode): every step's logits and the gradients."""
    fast, plain = _pair(name, window=6)
    frames, sa = _inputs(fast)
    out_f, grad_f = _grads(fast, frames, sa, bf16=False, all_steps=True)
    out_p, grad_p = _grads(plain, frames, sa, bf16=False, all_steps=True)
    assert out_f.shape == (8, 7, 3)
    torch.testing.assert_close(out_f, out_p, rtol=FP32_RTOL, atol=FP32_ATOL)
    for key, g in grad_p.items():
        scale = max(g.abs().max().item(), 1.0)
        torch.testing.assert_close(grad_f[key], g, rtol=FP32_RTOL, atol=FP32_ATOL * scale)


@pytest.mark.parametrize("name", ["ConvLSTM-SA-DF", "ConvGRU-D"])
def test_shared_window_inference_and_the_stream_equal_plain(name: str) -> None:
    """forward_windows (shared first conv, sliding rows) and stream_step, fast vs plain."""
    fast, plain = _pair(name)
    frames = torch.rand(12, fast.cfg.in_channels, 16, 16)
    index = torch.arange(7)[:, None] + torch.arange(5)[None, :]  # 7 consecutive windows
    sa = torch.randn(7, 5, 35)
    with torch.inference_mode():
        got = fast.forward_windows(frames, index, sa)
        want = plain.forward_windows(frames, index, sa)
        torch.testing.assert_close(got, want, rtol=FP32_RTOL, atol=FP32_ATOL)
        state_f: dict = {}
        state_p: dict = {}
        for t in range(5):
            a = fast.stream_step(frames[t : t + 1], sa[0:1, t], state_f)
            b = plain.stream_step(frames[t : t + 1], sa[0:1, t], state_p)
        torch.testing.assert_close(a, b, rtol=FP32_RTOL, atol=FP32_ATOL)
        torch.testing.assert_close(a, want[0:1], rtol=FP32_RTOL, atol=FP32_ATOL)


class PeepholeFreeLSTM(cells.ConvLSTMCell):
    """A researcher's variant: H_t = O ⊙ C_t (no tanh) - other equations, same parameters."""

    def step(self, x, state):
        gx = self.x2h(x)
        zeros = gx.new_zeros(gx.shape[0], self.channels, *gx.shape[2:])
        h, c = state if state is not None else (zeros, zeros)
        i, j, f, o = (gx + self.h2h(h)).chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(j)
        h = torch.sigmoid(o) * c
        return h, (h, c)


def test_a_cell_the_fast_path_does_not_know_runs_its_plain_step() -> None:
    fast, plain = _pair("ConvLSTM-SA-D")
    variant = PAM(fast.cfg, "fast")
    variant.cells = torch.nn.ModuleList(
        PeepholeFreeLSTM(c.in_channels, c.channels, c.stride) for c in fast.cells
    )
    variant.load_state_dict(fast.state_dict())
    assert not variant.runs_fast()
    assert variant.numerics(choose("fp32"))["implementation"] == "plain"
    frames, sa = _inputs(fast)
    with torch.no_grad():
        got, base = variant(frames, sa), fast(frames, sa)
        x, states = frames, [None, None]
        for t in range(frames.shape[1]):  # the subclass's own equations, by hand
            x = frames[:, t]
            for n, cell in enumerate(variant.cells):
                x, states[n] = cell.step(x, states[n])
        want = variant.fuse(x.reshape(8, -1), variant.sa(sa)[0])
    torch.testing.assert_close(got, want, rtol=0, atol=0)
    assert (got - base).abs().max() > 1e-3  # the variant's equations, not the kernel's


def test_the_registry_fingerprints_the_cells_it_computes(tmp_path, monkeypatch) -> None:
    """The registry matches today's cells; an edited copy of a cell (one equation changed) is
    refused with the old fingerprint, while an edit of comments and docstrings is not."""
    for cls, wanted in registry.SUPPORTED.items():
        assert registry.fingerprint(cls) == wanted, f"{cls.__name__}: update fast/registry.py"
    source = inspect.getsource(cells.ConvLSTMCell)
    variants = {
        "edited": source.replace("torch.sigmoid(o) * torch.tanh(c)", "torch.sigmoid(o) * c"),
        "reworded": source.replace('"""Eq. 3.6', '"""Thesis Eq. 3.6').replace("# Forget", "# The"),
    }
    supported = {}
    for label, text in variants.items():
        assert text != source
        path = tmp_path / f"cell_{label}.py"
        path.write_text("import torch\nfrom torch import Tensor, nn\n"
                        "from dpm.pam.cells import KERNEL, PAD, _zeros\n\n" + text)
        spec = importlib.util.spec_from_file_location(f"cell_{label}", path)
        module = importlib.util.module_from_spec(spec)
        monkeypatch.setitem(sys.modules, f"cell_{label}", module)  # inspect finds its file
        spec.loader.exec_module(module)
        cls = module.ConvLSTMCell
        monkeypatch.setitem(registry.SUPPORTED, cls, registry.SUPPORTED[cells.ConvLSTMCell])
        registry._known.cache_clear()
        supported[label] = registry.supports(cls(1, 4))
    registry._known.cache_clear()
    assert supported == {"edited": False, "reworded": True}


def test_without_a_compiler_a_fast_model_runs_plain(tmp_path) -> None:
    """No compiler: one logged warning, the model computes plain (and says so)."""
    code = (
        "import torch\n"
        "from dpm.pam.fast import kernels\n"
        "from dpm.hardware import choose\n"
        "from dpm.pam.model import PAM, PAMConfig\n"
        "assert kernels.library() is None\n"
        "m = PAM(PAMConfig('ConvGRU', 'none', 'D', 16, window=2, channels=[4]), 'fast')\n"
        "numerics = m.numerics(choose('fp32'))\n"
        "print(numerics['implementation'], tuple(m(torch.rand(2, 3, 1, 16, 16)).shape))\n"
    )
    env = {"CC": str(tmp_path / "no-such-cc"), "DPM_CACHE": str(tmp_path), "PATH": "/usr/bin"}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["plain", "(2,", "10)"]
    warnings = [line for line in run.stderr.splitlines() if line.startswith("dpm:")]
    assert len(warnings) == 1 and "gates.c" in warnings[0], run.stderr


def test_the_environment_switch_overrides_the_config(monkeypatch) -> None:
    from dpm.errors import InputError
    from dpm.pam.model import implementation

    assert implementation("fast") == "fast"
    monkeypatch.setenv("DPM_IMPLEMENTATION", "plain")
    assert implementation("fast") == "plain"
    assert not PAM(PAMConfig("ConvLSTM", "none", "D", 16), implementation("fast")).runs_fast()
    monkeypatch.setenv("DPM_IMPLEMENTATION", "reference")
    with pytest.raises(InputError, match="DPM_IMPLEMENTATION"):
        implementation("fast")
