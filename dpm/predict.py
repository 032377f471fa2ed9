"""`dpm predict`: a trained PAM on recordings of one's own, no labels needed.

    dpm predict --model results/models/pam/ConvLSTM-SA-D.safetensors --data mine.npz --out p.npz

The recording (.npz, the simulator's episode format; docs/architecture.md, "Your own
recordings"): `states` [E, T, 28] float32, `actions` [E, T, 7] float32, and what the model's
modality needs: `depth` [E, T, R, R] in metres and / or `frame` [E, T, R, R] uint8 grayscale,
R the model's resolution; `camera_near` / `camera_far` are not read (the model's normalisation
holds the depth range it was trained with). Writes `prob` [N, k] float32 (p_t+1..p_t+k of each
sample), `episode` [N] and `t` [N] (every t with j <= t <= T-1-k), and `horizons` [k].
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from dpm.io import load_npz, save_npz
from dpm.pam.inference import check_data, load_model, predict, run_precision
from dpm.pam.model import device
from dpm.provenance import Stage


def main(args: argparse.Namespace) -> int:
    torch.set_num_threads(args.threads)
    model, header = load_model(args.model)
    chosen = run_precision(header, device().type, where=args.model)
    data = load_npz(args.data)
    check_data(header, data, args.data)
    params = {"model": header["name"], "batch_size": args.batch_size}
    with Stage("predict", params, inputs=[args.model, args.data], outputs=[args.out]) as stage:
        stage.numerics = model.numerics(chosen)
        out = predict(model, header, data, args.batch_size, chosen.precision)
        out["horizons"] = np.arange(1, header["horizons"] + 1, dtype=np.int32)
        save_npz(args.out, out)
    return 0
