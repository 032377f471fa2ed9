"""The closed loop's trade-off: contacts avoided against task cost on the validation episodes,
one curve per controller over its tau (random: over its rate), oracle and reactive as points."""

from __future__ import annotations

from typing import Any

import numpy as np

STYLE = {
    "plan": ("tab:red", "o"),
    "sa": ("tab:orange", "s"),
    "vision": ("tab:blue", "^"),
    "random": ("tab:grey", "x"),
    "reactive": ("tab:green", "D"),
    "oracle": ("black", "*"),
}


def tradeoff(sweep: Any, choice: dict[str, Any], max_cost: float) -> Any:
    """sweep: avoid_sweep.csv (controller, setting, avoided, cost); choice: the val taus."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for name, (colour, marker) in STYLE.items():
        rows = sweep[sweep["controller"] == name].sort_values("cost")
        if rows.empty:
            continue
        ax.plot(
            100 * rows["cost"],
            100 * rows["avoided"],
            marker=marker,
            color=colour,
            label=name,
            linestyle="-" if len(rows) > 1 else "none",
        )
        if name in choice and name != "random":
            pick = rows[np.isclose(rows["setting"], choice[name])]
            ax.plot(
                100 * pick["cost"],
                100 * pick["avoided"],
                marker="o",
                markersize=12,
                markerfacecolor="none",
                color=colour,
            )
    ax.axvline(100 * max_cost, color="grey", linestyle=":", linewidth=1)
    ax.axhline(0, color="grey", linewidth=0.5)
    ax.set_xlabel("task cost (% of the task loop not done)")
    ax.set_ylabel("contacts avoided vs. none (%)")
    ax.set_title("Closed loop on validation episodes (circled: the tau chosen)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig
