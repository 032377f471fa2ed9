"""Anticipation as lead time: how many steps before a contact onset each predictor fired.

The thesis' Fig. 4.11 counts an onset as anticipated when all ten predictors "activate ahead of
ground truth activation"; read literally, a model that always fires passes it. Here a predictor
only gets credit when it did not raise a false alarm just before, so false alarms are penalised.
p_t+h firing at prediction time t claims a perturbation at its target step t+h:

- Events: contact onsets c of the simulator's truth (a contact step after one without) whose
  `quiet` steps before are contact-free and whose predictions t in [c-k-quiet, c-1] all exist.
- Predictor p_t+h fires at t when its probability reaches the configuration's threshold chosen
  on bar1_cw val (DDM labels), the threshold of every binarised output.
- False alarm: it fired with a target t+h in [c-quiet, c-1-tol], a contact-free step more than
  `tol` steps before the onset -> outcome `false_alarm` (its alarm says nothing about this
  onset).
- Otherwise the first firing at t_f in [c-h-tol, c-1] (targets from `tol` steps before the onset
  on) gives the lead time c - t_f (1..h+tol; a perfect p_t+h first fires at t = c-h: lead h)
  -> `anticipated`; no firing -> `missed`.
- "all": the onset counts when every predictor is anticipated (Fig. 4.11's criterion plus the
  false-alarm condition); its lead is the smallest of the k leads (by then all have fired).
- `fired_share`: the share that fired in the k steps before the onset, t in [c-k, c-1],
  regardless of false alarms (the thesis' reading), beside it; `always-fires` (p = 1
  everywhere) scores 1 there and 0 on `anticipated_share`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from dpm import metrics
from dpm.errors import InputError
from dpm.scoring import Predictions, onsets, prob_grid, timeline

ALWAYS = "always-fires"
DEFAULT_QUIET = 5
DEFAULT_TOLERANCE = 1


@dataclass(frozen=True)
class Event:
    """One onset of one predictor bank: per predictor its outcome and lead (0 if none)."""

    episode: int
    onset: int
    quiet_fired: np.ndarray  # [k] bool: a false alarm just before the onset
    lead: np.ndarray  # [k] int: c - first credited firing, 0 when there was none
    early: np.ndarray  # [k] bool: fired at some t in [c-k, c-1] (the thesis' reading)


def events(
    fired: np.ndarray, contact: np.ndarray, first_t: int, quiet: int, tol: int = DEFAULT_TOLERANCE
) -> list[Event]:
    """Events of one set. fired: [E, T, k] bool by prediction time (False where no sample);
    contact: [E, T] (-1 unknown); first_t: the first prediction time (j)."""
    if quiet <= tol:
        raise InputError(f"evaluate.lead_quiet ({quiet}) must exceed the tolerance ({tol})")
    n_ep, steps, k = fired.shape
    last_t = steps - 1 - k  # the last prediction time with a sample
    out = []
    for e, c in onsets(contact):
        if c - k - quiet < first_t or c - 1 > last_t or (contact[e, c - quiet : c] != 0).any():
            continue
        alarm, lead = np.zeros(k, bool), np.zeros(k, np.int64)
        for h in range(1, k + 1):
            # targets t+h in [c-quiet, c-1-tol]: prediction times [c-quiet-h, c-1-tol-h]
            alarm[h - 1] = fired[e, c - quiet - h : c - tol - h, h - 1].any()
            credited = np.flatnonzero(fired[e, c - h - tol : c, h - 1])
            lead[h - 1] = h + tol - credited[0] if credited.size else 0
        early = fired[e, c - k : c].any(axis=0)
        out.append(Event(e, c, alarm, lead, early))
    return out


def _fired(preds: Predictions, config: str, run: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
    """[E, T, k] firing grid of a config, baseline or `always-fires`, and its threshold."""
    if config == ALWAYS:
        score, thr = np.ones_like(run["prob"]), 1.0
    else:
        score, thr = preds.scores(config, run, "ddm"), preds.val_threshold(config, "ddm")
    grid = prob_grid({**run, "prob": score})
    return np.nan_to_num(grid, nan=-np.inf) >= thr, thr


def _share_interval(
    preds: Predictions, scenario: str, hit: np.ndarray, episode: np.ndarray, n_ep: int
) -> tuple[float, float]:
    """95 % episode-bootstrap interval of a share of onsets (the tables' resampling)."""
    if not hit.size:
        return float("nan"), float("nan")
    counts = np.stack(
        [np.bincount(episode, weights=hit, minlength=n_ep), np.bincount(episode, minlength=n_ep)],
        axis=1,
    )
    boot = preds.weights(scenario, "test", n_ep) @ counts
    share = metrics.precision(boot[:, 0], boot[:, 1] - boot[:, 0])  # hits / onsets
    q = [(1 - preds.bootstrap.level) / 2, (1 + preds.bootstrap.level) / 2]
    lo, hi = np.quantile(share, q)
    return float(lo), float(hi)


def _rows(
    preds: Predictions, config: str, slug: str, run: dict[str, np.ndarray], quiet: int, tol: int
) -> list[dict]:
    k = run["prob"].shape[1]
    fired, thr = _fired(preds, config, run)
    evs = events(fired, timeline(run, "contact"), int(run["t"].min()), quiet, tol)
    n_ep = int(run["episode"].max()) + 1
    episode = np.array([ev.episode for ev in evs], np.int64)
    quiet_fired = np.array([ev.quiet_fired for ev in evs], bool).reshape(-1, k)
    lead = np.array([ev.lead for ev in evs], np.int64).reshape(-1, k)
    early = np.array([ev.early for ev in evs], bool).reshape(-1, k)
    ok = ~quiet_fired & (lead > 0)
    # per column: (name, anticipated, lead, false alarm, fired in the run-up)
    columns = [
        (f"p_t+{h + 1}", ok[:, h], lead[:, h], quiet_fired[:, h], early[:, h]) for h in range(k)
    ]
    all_ok = ok.all(axis=1)
    all_lead = np.where(all_ok, lead.min(axis=1), 0)
    columns.append(("all", all_ok, all_lead, quiet_fired.any(axis=1), early.all(axis=1)))
    rows = []
    for horizon, hit, lead_h, alarm, runup in columns:
        n = int(hit.size)
        lo, hi = _share_interval(preds, slug, hit.astype(np.float64), episode, n_ep)
        leads = lead_h[hit]
        rows.append(
            {
                "config": config,
                "scenario": preds.names[slug],
                "horizon": horizon,
                "onsets": n,
                "anticipated": int(hit.sum()),
                "missed": int((~hit & ~alarm).sum()),
                "false_alarm": int(alarm.sum()),
                "anticipated_share": float(hit.mean()) if n else float("nan"),
                "anticipated_share_lo": lo,
                "anticipated_share_hi": hi,
                "fired_share": float(runup.mean()) if n else float("nan"),
                "lead_median": float(np.median(leads)) if leads.size else float("nan"),
                "lead_mean": float(np.mean(leads)) if leads.size else float("nan"),
                **{f"lead_{s}": int((leads == s).sum()) for s in range(1, k + tol + 1)},
                "threshold": thr,
            }
        )
    return rows


def lead_table(
    preds: Predictions, quiet: int = DEFAULT_QUIET, tol: int = DEFAULT_TOLERANCE
) -> pd.DataFrame:
    """lead_times.csv: config (models in selection order, SA-only, persistence, always-fires)
    x scenario (test splits) x predictor (p_t+1..p_t+k, then `all`)."""
    from dpm.scoring import ordered

    configs = [*ordered(preds), ALWAYS]
    rows = []
    for config in configs:
        for slug in preds.names:
            if not preds.has(preds.configs[0], slug, "test"):
                continue
            run = preds.get(preds.configs[0] if config == ALWAYS else config, slug, "test")
            rows += _rows(preds, config, slug, run, quiet, tol)
    return pd.DataFrame(rows)
