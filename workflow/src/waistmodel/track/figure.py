"""The figure of a recorded run in the style of the paper's Fig. 12: per cable, the theoretical
(scheduled) and the experimental lengths over time, and their errors.

Drawn from the run's series (``execution.parquet``'s columns), so the stage's PNG and the subject
report's section are the same picture.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from waistmodel.cables.kinematics import N_CABLES
from waistmodel.figures import new_figure, thinned

__all__ = ["execution_figure"]


def execution_figure(series: Mapping[str, np.ndarray], title: str = ""):
    """A matplotlib figure: one row per cable; left the scheduled paid-out length ``lc`` and the
    logged one (and, with a platform trial, the length its captured pose implies), right the
    errors (logged − scheduled; implied − scheduled geometric length)."""
    drawn = thinned(len(series["t_s"]))
    part = {name: np.asarray(values)[drawn] for name, values in series.items()}
    t = part["t_s"]
    implied = "implied1_mm" in part
    fig = new_figure(10.0, 9.0, margins_in=(0.85, 0.55, 0.15, 0.45), wspace=0.25, hspace=0.12)
    axes = fig.subplots(N_CABLES, 2, sharex=True)
    for i in range(1, N_CABLES + 1):
        left, right = axes[i - 1]
        left.plot(t, part[f"lc{i}_mm"], color="0.2", lw=1.2, label="theoretical (schedule)")
        left.plot(t, part[f"log{i}_mm"], color="C0", lw=0.9, ls="--", label="experimental (log)")
        right.plot(t, part[f"error{i}_mm"], color="C0", lw=0.9, label="log − schedule")
        if implied:
            left.plot(t, part[f"implied{i}_mm"], color="C1", lw=0.9, ls=":", label="platform pose")
            right.plot(t, part[f"implied_error{i}_mm"], color="C1", lw=0.9, label="pose − schedule")
        left.set_ylabel(f"cable {i} (mm)")
        right.set_ylabel("error (mm)")
        right.axhline(0.0, color="0.6", lw=0.6)
        for ax in (left, right):
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("schedule time t (s)")
    axes[0, 0].legend(
        fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, frameon=False
    )
    axes[0, 1].legend(
        fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False
    )
    if title:
        fig.suptitle(title, fontsize=9, y=0.995)
    return fig
