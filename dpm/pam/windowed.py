"""A PAM scored every step on a fresh window of j+1 frames, as it was trained.

`StreamingPAM` carries the recurrent state from the episode's first step: after j+1 steps it
has seen more frames than any training window (dpm/pam/inference.py), and over a 200-step
closed-loop episode the carried state drifts from what the model learned. `WindowedPAM` keeps
the last j steps' inputs (frame, state, the plan the arm committed to) and, for each decision,
replays them from a reset state before scoring the candidates: every risk is the windowed
forward of training and evaluation (`predict`) on the window t-j .. t, at j+1 stream steps a
decision (the replayed steps score one plan each). Same interface as StreamingPAM (`reset`,
`candidates`, `commit`, `step`, `plan_steps`, `header`), so a controller takes either
(avoid.stream: carried | window).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from dpm.errors import InputError
from dpm.pam.inference import StreamingPAM
from dpm.pam.model import PAM


class WindowedPAM:
    def __init__(self, model: PAM, header: dict[str, Any], precision: str | None = None) -> None:
        self.inner = StreamingPAM(model, header, precision)
        self.header, self.plan_steps = header, self.inner.plan_steps
        self.window = int(header["window"])
        self.reset()

    def reset(self) -> None:
        # the last j committed steps: (state, plan [m, 7], depth, frame)
        self.past: deque[tuple[Any, np.ndarray, Any, Any]] = deque(maxlen=self.window)
        self.pending: tuple[Any, np.ndarray, Any, Any] | None = None

    def candidates(
        self,
        state: np.ndarray,
        plans: np.ndarray,
        depth: np.ndarray | None = None,
        frame: np.ndarray | None = None,
    ) -> np.ndarray:
        """C candidate plans [C, m', 7] for this step -> [C, k], on the window t-j .. t."""
        if self.pending is not None:
            raise InputError(
                "WindowedPAM.candidates: the last candidates were not committed: call "
                "commit(c) with the plan the arm carried out first"
            )
        stream = self.inner
        stream.reset()
        for s, plan, d, f in self.past:
            stream.candidates(s, plan[None], d, f)
            stream.commit(0)
        prob = stream.candidates(state, plans, depth, frame)
        self.pending = (state, np.asarray(plans, np.float32), depth, frame)
        return prob

    def commit(self, c: int) -> None:
        """Carry on with candidate c: its plan joins the window the next steps replay."""
        if self.pending is None:
            raise InputError("WindowedPAM.commit: no pending candidates (call candidates first)")
        self.inner.commit(c)  # checks c
        state, plans, depth, frame = self.pending
        self.past.append((state, plans[c], depth, frame))
        self.pending = None

    def step(
        self,
        state: np.ndarray,
        action: np.ndarray,
        depth: np.ndarray | None = None,
        frame: np.ndarray | None = None,
    ) -> np.ndarray:
        """One plan (a_t [7] or [m', 7]) -> [k], then committed."""
        plan = np.asarray(action, np.float32)
        prob = self.candidates(state, (plan[None] if plan.ndim == 1 else plan)[None], depth, frame)
        self.commit(0)
        return prob[0]
