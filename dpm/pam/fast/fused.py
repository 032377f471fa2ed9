"""The gate arithmetic of Eq. 3.6 / 3.7 as native kernels (native/gates.c), with autograd.

After the convolutions, a training step's time went to the gate arithmetic done op by op:
about ten elementwise kernels per cell step, each a pass over memory, plus the copies that make
per-gate blocks contiguous, autograd's bookkeeping of each op, and the concatenations it does to
reassemble per-step gradients. gates.c does one cell step's gates in one pass forward and one
pass backward, straight on the channels_last rows of the conv outputs, in fp32 (bf16 in, as
autocast hands it; the carried state fp32); the per-step gradients of the batched input-path
conv are written into one buffer instead of being concatenated, as are the steps' H
(buffers.py). tests/test_pam_fast.py holds these against the plain cells (dpm/pam/cells.py),
values and gradients. The kernels are single-threaded (dpm's jobs run one thread each).
"""

from __future__ import annotations

import torch
from torch import Tensor

from dpm.pam.fast.buffers import SequenceGrad, Slot, dense, empty_image, image
from dpm.pam.fast.kernels import call

__all__ = [
    "lstm_step",
    "gru_first",
    "gru_reset",
    "gru_blend",
]


def _gx(gx_all: Tensor, steps: int) -> tuple[int, int, int, int, int]:
    """(B, H, W, M = B*H*W, K = G*C) of one step of a time-major conv output."""
    n, k, h, w = gx_all.shape
    return n // steps, h, w, n // steps * h * w, k


def lstm_step(
    gx_all: Tensor,
    t: int,
    steps: int,
    gh: Tensor | None,
    c_prev: Tensor | None,
    grads: SequenceGrad | None,
    out: Slot | None = None,
) -> tuple[Tensor, Tensor]:
    """Eq. 3.6 for step t: (H in the conv dtype, C fp32), both channels_last [B, C, H, W];
    H written into the slot `out` when given."""
    if grads is not None and torch.is_grad_enabled():
        return LSTMStep.apply(gx_all, gh, c_prev, t, steps, grads, out)
    h, c, _ = _lstm_forward(gx_all, gh, c_prev, t, steps, out, save=False)
    return h, c


def _lstm_forward(
    gx_all: Tensor,
    gh: Tensor | None,
    c_prev: Tensor | None,
    t: int,
    steps: int,
    out: Slot | None,
    save: bool,
) -> tuple[Tensor, Tensor, Tensor | None]:
    b, hh, ww, m, k = _gx(gx_all, steps)
    c = k // 4
    h = _h_low(out, b, hh, ww, c, gx_all.dtype)
    c_new = empty_image(b, hh, ww, c, torch.float32)
    act = torch.empty(m, 5 * c) if save else None
    call(
        "lstm_forward",
        gx_all.dtype,
        m,
        c,
        (dense(gx_all), t * m * k),
        k,
        None if gh is None else dense(gh),
        k,
        None if c_prev is None else dense(c_prev),
        c_new,
        h,
        act,
    )
    return h, c_new, act


class LSTMStep(torch.autograd.Function):
    """Autograd of Eq. 3.6 on step t (see lstm_step)."""

    @staticmethod
    def forward(ctx, gx_all, gh, c_prev, t, steps, grads, out):  # type: ignore[override]
        h, c_new, act = _lstm_forward(gx_all, gh, c_prev, t, steps, out, save=True)
        ctx.save_for_backward(act, c_prev)
        ctx.t, ctx.grads, ctx.has_gh = t, grads, gh is not None
        return h, c_new

    @staticmethod
    def backward(ctx, dh, dc):  # type: ignore[override]
        act, c_prev = ctx.saved_tensors
        grads: SequenceGrad = ctx.grads
        m, c = act.shape[0], act.shape[1] // 5
        mine = grads.rows(ctx.t)
        dcp = None if c_prev is None else torch.empty(m, c)
        call(
            "lstm_backward",
            grads.dtype,
            m,
            c,
            act,
            None if c_prev is None else dense(c_prev),
            dense(dh.to(grads.dtype)),
            dense(dc.float()),
            mine,
            4 * c,
            dcp,
        )
        d_gh = image(mine, dh) if ctx.has_gh else None
        d_cp = None if dcp is None else image(dcp, dh)
        d_all = grads.image() if ctx.t == 0 else None
        return d_all, d_gh, d_cp, None, None, None, None


def _h_low(out: Slot | None, b: int, hh: int, ww: int, c: int, dtype: torch.dtype) -> Tensor:
    """Where a step's H in the conv dtype goes: its slot of a StepOutputs, or a new tensor."""
    return empty_image(b, hh, ww, c, dtype) if out is None else out[0].step(out[1])


def gru_first(
    gx_all: Tensor, t: int, steps: int, grads: SequenceGrad | None, out: Slot | None = None
) -> tuple[Tensor, Tensor]:
    """Eq. 3.7 with H_prev = 0 for step t: (H fp32, H in the conv dtype, into out if given)."""
    if grads is not None and torch.is_grad_enabled():
        return GRUFirst.apply(gx_all, t, steps, grads, out)
    return _gru_first_forward(gx_all, t, steps, out, save=False)[:2]


def _gru_first_forward(
    gx_all: Tensor, t: int, steps: int, out: Slot | None, save: bool
) -> tuple[Tensor, Tensor, Tensor | None]:
    b, hh, ww, m, k = _gx(gx_all, steps)
    c = k // 3
    h, h_low = empty_image(b, hh, ww, c, torch.float32), _h_low(out, b, hh, ww, c, gx_all.dtype)
    act = torch.empty(m, 2 * c) if save else None
    call("gru_first_forward", gx_all.dtype, m, c, (dense(gx_all), t * m * k), k, h, h_low, act)
    return h, h_low, act


class GRUFirst(torch.autograd.Function):
    """Autograd of Eq. 3.7 at H_prev = 0 (see gru_first)."""

    @staticmethod
    def forward(ctx, gx_all, t, steps, grads, out):  # type: ignore[override]
        h, h_low, act = _gru_first_forward(gx_all, t, steps, out, save=True)
        ctx.save_for_backward(act)
        ctx.t, ctx.grads = t, grads
        return h, h_low

    @staticmethod
    def backward(ctx, dh, dh_low):  # type: ignore[override]
        (act,) = ctx.saved_tensors
        grads: SequenceGrad = ctx.grads
        m, c = act.shape[0], act.shape[1] // 2
        call(
            "gru_first_backward",
            grads.dtype,
            m,
            c,
            act,
            dense(dh.float()),
            dense(dh_low.to(grads.dtype)),
            grads.rows(ctx.t),
            3 * c,
        )
        return (grads.image() if ctx.t == 0 else None), None, None, None, None


def gru_reset(
    gx_all: Tensor,
    t: int,
    steps: int,
    gh_zr: Tensor,
    h: Tensor,
    grads: SequenceGrad | None,
    out: Slot | None = None,
) -> tuple[Tensor, Tensor]:
    """Eq. 3.7's gates for step t: (Z fp32, R ⊙ H_prev in the conv dtype, into out if given:
    the h2n conv's inputs of all steps in one buffer, which its one weight gradient reads)."""
    if grads is not None and torch.is_grad_enabled():
        return GRUReset.apply(gx_all, gh_zr, h, t, steps, grads, out)
    return _gru_reset_forward(gx_all, gh_zr, h, t, steps, out, save=False)[:2]


def _gru_reset_forward(
    gx_all: Tensor, gh_zr: Tensor, h: Tensor, t: int, steps: int, out: Slot | None, save: bool
) -> tuple[Tensor, Tensor, Tensor | None]:
    b, hh, ww, m, k = _gx(gx_all, steps)
    c = k // 3
    z, rh = empty_image(b, hh, ww, c, torch.float32), _h_low(out, b, hh, ww, c, gx_all.dtype)
    r = torch.empty(m, c) if save else None
    call(
        "gru_reset_forward",
        gx_all.dtype,
        m,
        c,
        (dense(gx_all), t * m * k),
        k,
        dense(gh_zr.to(gx_all.dtype)),
        dense(h.float()),
        z,
        rh,
        r,
    )
    return z, rh, r


class GRUReset(torch.autograd.Function):
    """Autograd of Eq. 3.7's Z and R (see gru_reset)."""

    @staticmethod
    def forward(ctx, gx_all, gh_zr, h, t, steps, grads, out):  # type: ignore[override]
        z, rh, r = _gru_reset_forward(gx_all, gh_zr, h, t, steps, out, save=True)
        ctx.save_for_backward(z, r, h)
        ctx.t, ctx.grads = t, grads
        return z, rh

    @staticmethod
    def backward(ctx, dz, drh):  # type: ignore[override]
        z, r, h = ctx.saved_tensors
        grads: SequenceGrad = ctx.grads
        m, c = r.shape
        d_gh = grads.extra("zr", ctx.t, 2 * c)
        d_h = torch.empty(m, c)
        call(
            "gru_reset_backward",
            grads.dtype,
            m,
            c,
            z,
            r,
            dense(h.float()),
            dense(dz.float()),
            dense(drh.to(grads.dtype)),
            grads.rows(ctx.t),
            3 * c,
            d_gh,
            d_h,
            grads.blend_dh.pop(ctx.t, None),
        )
        d_all = grads.image() if ctx.t == 0 else None
        return d_all, image(d_gh, h), image(d_h, h), None, None, None, None


def gru_blend(
    gx_all: Tensor,
    t: int,
    steps: int,
    gh_n: Tensor,
    z: Tensor,
    h: Tensor,
    grads: SequenceGrad | None,
    out: Slot | None = None,
) -> tuple[Tensor, Tensor]:
    """Eq. 3.7's update for step t: (H_t fp32, H_t in the conv dtype, into out if given)."""
    if grads is not None and torch.is_grad_enabled():
        return GRUBlend.apply(gx_all, gh_n, z, h, t, steps, grads, out)
    return _gru_blend_forward(gx_all, gh_n, z, h, t, steps, out, save=False)[:2]


def _gru_blend_forward(
    gx_all: Tensor,
    gh_n: Tensor,
    z: Tensor,
    h: Tensor,
    t: int,
    steps: int,
    out: Slot | None,
    save: bool,
) -> tuple[Tensor, Tensor, Tensor | None]:
    b, hh, ww, m, k = _gx(gx_all, steps)
    c = k // 3
    h_new, h_low = empty_image(b, hh, ww, c, torch.float32), _h_low(out, b, hh, ww, c, gx_all.dtype)
    n = torch.empty(m, c) if save else None
    call(
        "gru_blend_forward",
        gx_all.dtype,
        m,
        c,
        (dense(gx_all), t * m * k + 2 * c),
        k,
        dense(gh_n.to(gx_all.dtype)),
        dense(z),
        dense(h.float()),
        h_new,
        h_low,
        n,
    )
    return h_new, h_low, n


class GRUBlend(torch.autograd.Function):
    """Autograd of Eq. 3.7's update H_t (see gru_blend). The gradient of H_t-1 is handed to
    the same step's GRUReset (same H_t-1, backward after this one), which returns the sum."""

    @staticmethod
    def forward(ctx, gx_all, gh_n, z, h, t, steps, grads, out):  # type: ignore[override]
        h_new, h_low, n = _gru_blend_forward(gx_all, gh_n, z, h, t, steps, out, save=True)
        ctx.save_for_backward(n, z, h)
        ctx.t, ctx.grads = t, grads
        return h_new, h_low

    @staticmethod
    def backward(ctx, dh, dh_low):  # type: ignore[override]
        n, z, h = ctx.saved_tensors
        grads: SequenceGrad = ctx.grads
        m, c = n.shape
        d_gh, d_z, d_h = grads.extra("n", ctx.t, c), torch.empty(m, c), torch.empty(m, c)
        call(
            "gru_blend_backward",
            grads.dtype,
            m,
            c,
            n,
            dense(z),
            dense(h.float()),
            dense(dh.float()),
            dense(dh_low.to(grads.dtype)),
            (grads.rows(ctx.t), 2 * c),
            3 * c,
            d_gh,
            d_z,
            d_h,
        )
        # H_t-1's gradient through (1 - Z) ⊙ H_t-1 goes to this step's reset, which adds it to
        # its own (autograd would add the two in a separate pass; the reset runs after this)
        grads.blend_dh[ctx.t] = d_h
        return None, image(d_gh, h), image(d_z, h), None, None, None, None, None
