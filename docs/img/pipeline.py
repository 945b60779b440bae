"""Draw docs/img/pipeline.png, the pipeline diagram of the README and the docs.

Run from the repository root after changing the stages: ``.venv/bin/python docs/img/pipeline.py``.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).with_name("pipeline.png")

STAGES = [
    ("raw/", "C3D, TRC, CSV,\nMotion-BIDS\n+ cohort sheet"),
    ("ingest", "markers.parquet\npelvis.parquet\n(subject frame)"),
    ("model", "cycles.csv\nmodel.json\n(a'x, a'y, ω, A1–A7)"),
    ("plan", "plan/plan.json\ntrajectory.parquet\n(B-spline optimum)"),
    ("cables", "cables.csv\ncables.json\n(verdict, limits)"),
    ("report", "report.html\n(self-contained)"),
]


def main() -> None:
    fig, ax = plt.subplots(figsize=(12, 3.1), dpi=110)
    ax.set_xlim(0, 12.35)
    ax.set_ylim(0, 3.1)
    ax.axis("off")
    width, gap = 1.7, 0.34
    for i, (name, files) in enumerate(STAGES):
        x = 0.15 + i * (width + gap)
        colour = "#e8eaf6" if i else "#f5f5f5"
        ax.add_patch(
            FancyBboxPatch(
                (x, 1.05), width, 1.65, boxstyle="round,pad=0.02,rounding_size=0.12",
                facecolor=colour, edgecolor="#3f51b5", linewidth=1.4,
            )
        )  # fmt: skip
        ax.text(x + width / 2, 2.4, name, ha="center", va="center", fontsize=13, weight="bold")
        ax.text(x + width / 2, 1.65, files, ha="center", va="center", fontsize=9, linespacing=1.4)
        if i:
            ax.add_patch(
                FancyArrowPatch(
                    (x - gap + 0.02, 1.9), (x - 0.02, 1.9), arrowstyle="-|>", mutation_scale=14,
                    color="#3f51b5", linewidth=1.4,
                )
            )  # fmt: skip
    ax.text(
        6.2,
        0.55,
        "one chain per model unit (a subject's trials of one session), run by Snakemake "
        "(locally or on SLURM)\nall units → results/cohort/summary.csv, summary.html;   "
        "the paper's Tables 1–2 and §3.3 case → results/paper/",
        ha="center",
        va="center",
        fontsize=9.5,
        color="#333333",
        linespacing=1.6,
    )
    fig.savefig(OUT, bbox_inches="tight", pad_inches=0.08, facecolor="white")


if __name__ == "__main__":
    main()
