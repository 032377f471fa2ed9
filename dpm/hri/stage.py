"""`dpm simulate-hri`: one simulated subject's session (thesis §4.2).

`dpm simulate-hri --subject S03 --out results/hri/subjects/S03.npz`: one simulated subject's
session (body, habits and interaction plan from the config's `hri` section and seed), with the
bar experiment's arm, camera and contact truth; the same npz keys as a scenario split, so the
shared stages (`dpm label`, `dpm train-pam`, `dpm evaluate`) read it unchanged.
`--subject child` (a kind of `hri.heldout`): a held-out subject, drawn from `hri.people`
with that kind's ranges replaced (beyond the thesis), never in any fold.
"""

from __future__ import annotations

import argparse
import copy
from typing import Any

import numpy as np

from dpm.config import parse_params, section_defaults
from dpm.errors import InputError
from dpm.hri.episode import simulate_subject
from dpm.io import save_npz
from dpm.provenance import Stage


def subject_index(name: str, params: dict) -> int:
    """'S03' -> 2, checked against hri.subjects; a held-out kind -> subjects + its position."""
    n = params["subjects"]
    kinds = list(params.get("heldout", {}))
    if name in kinds:
        return n + kinds.index(name)
    if len(name) < 2 or name[0] != "S" or not name[1:].isdigit() or not 1 <= int(name[1:]) <= n:
        raise InputError(
            f"--subject: '{name}' is not one of S01..S{n:02d} (hri.subjects = {n})"
            f" or of the hri.heldout kinds {kinds}"
        )
    return int(name[1:]) - 1


def session_params(params: dict[str, Any], name: str) -> dict[str, Any]:
    """The hri section a subject's session is simulated with: as it is for S01.., with the
    kind's people ranges and `heldout_steps` for a held-out kind."""
    heldout = params.get("heldout", {})
    if name not in heldout:
        return params
    out = copy.deepcopy(params)
    out["people"].update(heldout[name])
    out["steps"] = params["heldout_steps"]
    return out


def main(args: argparse.Namespace) -> int:
    """`dpm simulate-hri`: one subject's session .npz and its provenance sidecar."""
    params = parse_params(args.params, "simulate_hri")
    defaults = section_defaults("hri")
    params = {**{k: defaults[k] for k in ("camera", "arm_grey")}, **params}
    index = subject_index(args.subject, params)
    with Stage("simulate_hri", params, inputs=[], outputs=[args.out], seeds={"seed": args.seed}):
        arrays = simulate_subject(session_params(params, args.subject), args.seed, index)
        arrays["subject"] = np.array([args.subject])
        save_npz(args.out, arrays)
    contact = arrays["contact"][0]
    peak = float(arrays["contact_force"][0].max())
    high = params["force_range"][1]
    print(
        f"simulate-hri {args.subject}: {int(contact.sum())} contact steps of {contact.size},"
        f" {int((~arrays['plan_feint'][0] & (arrays['plan_t_contact'][0] > 0)).sum())} touches,"
        f" {int(arrays['plan_feint'][0].sum())} feints, peak force {peak:.1f} N"
        f" ({'within' if peak <= high else 'ABOVE'} hri.force_range's {high:g} N)"
    )
    return 0
