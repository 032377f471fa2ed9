"""The closed loop's trade-off as frontiers: contacts avoided against task cost, one curve per
controller over its settings on the validation episodes (tau or lambda; random: its rate; ssm:
its distance d; the oracle over its lambda where the rule is cost-aware), and each controller's
test run at its chosen setting on avoid.scenario (filled, with its 95 % paired intervals)."""

from __future__ import annotations

from typing import Any

import numpy as np

STYLE = {
    "plan": ("tab:red", "o"),
    "sa": ("tab:orange", "s"),
    "vision": ("tab:blue", "^"),
    "random": ("tab:grey", "x"),
    "ssm": ("tab:purple", "v"),
    "reactive": ("tab:green", "D"),
    "oracle": ("black", "*"),
}


def tradeoff(
    sweep: Any, choice: dict[str, Any], max_cost: float, test: Any = None, scenario: str = ""
) -> Any:
    """sweep: avoid_sweep.csv (controller, setting, avoided, cost); choice: the val settings;
    test: avoid.csv's rows of `scenario` (controller, avoided, task_cost and their intervals)."""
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
        if test is not None and name in set(test["controller"]):
            r = test[test["controller"] == name].iloc[0]
            ax.errorbar(
                100 * r["task_cost"],
                100 * r["avoided"],
                xerr=[
                    [100 * (r["task_cost"] - r["task_cost_lo"])],
                    [100 * (r["task_cost_hi"] - r["task_cost"])],
                ],
                yerr=[
                    [100 * (r["avoided"] - r["avoided_lo"])],
                    [100 * (r["avoided_hi"] - r["avoided"])],
                ],
                marker=marker,
                markersize=9,
                color=colour,
                alpha=0.8,
                linewidth=0.8,
            )
    ax.axvline(100 * max_cost, color="grey", linestyle=":", linewidth=1)
    ax.axhline(0, color="grey", linewidth=0.5)
    ax.set_xlabel("task cost (% of the task loop not done)")
    ax.set_ylabel("contacts avoided vs. none (%)")
    where = f"; filled: test, {scenario}" if test is not None else ""
    ax.set_title(
        f"Closed loop: validation frontiers (circled: the setting chosen{where})", fontsize=9
    )
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig
