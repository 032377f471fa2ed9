"""The training loss of the PAM (thesis Eq. 3.8), shared by training and model selection."""

from __future__ import annotations

import torch
from torch import Tensor, nn


def weighted_bce(
    logits: Tensor, target: Tensor, pos_weight: float, mask: Tensor | None = None
) -> Tensor:
    """Eq. 3.8 on logits (numerically stable): mean of -(w y log s(z) + (1-y) log(1-s(z))).

    The thesis prints log(1 - log p^) in the second term; the standard weighted BCE is meant.
    mask [B, T] (sequence mode): only the scored steps count.
    """
    loss = nn.functional.binary_cross_entropy_with_logits(
        logits.float(), target, pos_weight=torch.tensor(float(pos_weight)), reduction="none"
    )
    if mask is None:
        return loss.mean()
    m = mask[..., None].to(loss.dtype).expand_as(loss)
    return (loss * m).sum() / m.sum().clamp_min(1.0)
