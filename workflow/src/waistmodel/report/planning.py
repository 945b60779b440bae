"""The planning and cable sections of the subject report (paper Figs. 4-12): the three methods,
the factor surfaces, the jerk before and after optimisation, the optimised trajectory and the cable
schedule, drawn from the plan and cable files only (:mod:`waistmodel.plan.planfile`)."""

from __future__ import annotations

import numpy as np

from waistmodel.figures import new_figure, thinned
from waistmodel.plan.planfile import read_methods
from waistmodel.report.page import Page
from waistmodel.report.tables import as_float

__all__ = ["FACTOR_KEY", "METHOD_KEY", "PLANNING_SECTIONS", "corner_table"]

_AXES = ("x", "y", "z")
_METHOD_STYLE = {
    # the quintic and the cycloid pass the same points at the same times and nearly coincide:
    # the quintic wide and pale underneath, the cycloid dashed on top, so that both show
    "quintic": dict(color="#1f77b4", lw=3.2, alpha=0.55, zorder=2),
    "cycloid": dict(color="#2ca02c", lw=1.3, ls=(0, (4, 2)), zorder=3),
    "B-spline optimum": dict(color="#d62728", lw=1.8, zorder=4),
}


def _method_curves(data: dict) -> tuple[np.ndarray, dict]:
    """The three methods' curves as the plan stage wrote them."""
    t, stored = read_methods(data["methods"])
    curves = {
        "quintic": stored["quintic"],
        "cycloid": stored["cycloid"],
        "B-spline optimum": stored["optimum"],
    }
    return t, curves


def _method_figures(page: Page, data: dict) -> None:
    t, curves = _method_curves(data)
    drawn = thinned(len(t))
    page.heading("Three planning methods (paper Figs. 4–7)")
    names = ["displacement (mm)", "velocity (mm/s)", "acceleration (mm/s²)", "jerk (mm/s³)"]
    fig = new_figure(11.0, 9.0, margins_in=(0.75, 0.5, 0.12, 0.6), wspace=0.22, hspace=0.12)
    axes = fig.subplots(4, 3, sharex=True)
    for nu, quantity in enumerate(names):
        for k, axis in enumerate(_AXES):
            for method, values in curves.items():
                axes[nu, k].plot(
                    t[drawn], values[nu][drawn, k], label=method, **_METHOD_STYLE[method]
                )
            axes[nu, k].grid(alpha=0.3)
            axes[nu, k].locator_params(nbins=4)  # small panels: 3-5 ticks read as well, draw faster
            axes[0, k].set_title(f"{axis.upper()} axis", fontsize=10)
            axes[-1, k].set_xlabel("t (s)")
        axes[nu, 0].set_ylabel(quantity, fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=3, fontsize=9, frameon=False)
    page.figure(
        fig,
        "Displacement, velocity, acceleration and jerk of the three methods "
        "(rows) per axis (columns): paper Figs. 4-7. The quintic (wide pale blue) and the "
        "cycloid (dashed green) nearly coincide: where only one line seems drawn, it is both.",
        "methods",
    )
    # the side-by-side the plan stage computed (peaks per segment, exact B-spline j_max): one
    # column per method (fits the page), one row per peak
    peaks = (("peak_speed_mm_s", "v"), ("peak_accel_mm_s2", "a"), ("peak_jerk_mm_s3", "jerk"))
    table = {
        "peak": [
            *(f"max |{label}{axis}|" for _, label in peaks for axis in _AXES),
            "jerk at start",
            "jerk at end",
            "passes A1–A7",
        ]
    }
    for key, summary in data["plan"]["methods"].items():
        table[key.replace("_", " ")] = [
            *(as_float(summary[field][k]) for field, _ in peaks for k in range(len(_AXES))),
            as_float(summary["jerk_start_mm_s3"]),
            as_float(summary["jerk_end_mm_s3"]),
            summary["passes_feature_points"],
        ]
    page.table(table, digits=3, left=["peak"])
    page.key(METHOD_KEY)


METHOD_KEY = (
    ("quintic, cycloid", "point-to-point paths through the feature points A1–A7 (the paper's "
     "comparison methods); quintic rest stops at each point, quintic reference passes it at the "
     "reference path's speed"),
    ("bspline uniform, optimum", "the smooth training path before optimisation (ka = kb = 1) "
     "and after: the optimum is the path the robot runs"),
    ("max |vx| …", "largest speed (v, mm/s), acceleration (a, mm/s²) and jerk (mm/s³) along "
     "each axis, from plan.json"),
    ("jerk at start, end", "the jerk the path starts and ends with, mm/s³: 0 starts and stops "
     "gently"),
    ("passes A1–A7", "whether the path goes through every feature point"),
)  # fmt: skip
"""The key under the three methods' table."""


def _factor_figures(page: Page, data: dict) -> None:
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.ticker import LogFormatter

    grid, plan = data["grid"], data["plan"]
    optimum = plan["optimum"]
    page.heading("Rehabilitation evaluation factors over (ka, kb) (paper Fig. 8)")
    fig = new_figure(11.0, 3.8, margins_in=(0.7, 0.5, 0.45, 0.3), wspace=0.5)
    axes = fig.subplots(1, 3)
    valid = grid["valid"]
    kas, kbs = np.unique(grid["ka"]), np.unique(grid["kb"])
    # the grid's rows on the (kb, ka) lattice; NaN where a point is not valid
    rows = np.searchsorted(kbs, grid["kb"][valid])
    cols = np.searchsorted(kas, grid["ka"][valid])
    for axis, column, label in zip(
        axes,
        ("j_max", "alpha_max", "h_max"),
        ("j_max (mm/s³)", "α_max (rad)", "h_max (mm)"),
        strict=True,
    ):
        values = np.full((len(kbs), len(kas)), np.nan)
        values[rows, cols] = grid[column][valid].astype(float)
        low, high = np.nanpercentile(values, [1, 95])  # the edge kb -> 1.5 explodes
        log = column == "j_max"
        norm = LogNorm(low, high) if log else Normalize(low, high)
        image = axis.pcolormesh(kas, kbs, values, shading="auto", cmap="viridis", norm=norm)
        bar = fig.colorbar(image, ax=axis, shrink=0.85)
        if log:  # plain tick labels (4, 20, 1e+03): the default mathtext ones cost more to
            # lay out than the rest of the figure
            bar.ax.yaxis.set_major_formatter(LogFormatter())
            bar.ax.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False))
        infeasible = valid & ~grid["feasible"]
        if infeasible.any():
            axis.plot(grid["ka"][infeasible], grid["kb"][infeasible], ",", color="white", alpha=0.4)
        axis.plot(optimum["ka"], optimum["kb"], "r*", ms=12, mec="white")
        axis.set_title(label, fontsize=10)
        axis.set_xlabel("ka")
        axis.set_ylabel("kb")
    page.figure(
        fig,
        "Factor surfaces over the node parameters (colour range clipped to the 1st-95th "
        "percentile; j_max on a log scale); the star is the constrained optimum, white dots "
        "are grid points outside the constraints.",
        "factors",
    )
    names = ("uniform", "optimum")
    factors = {"ka": "ka", "kb": "kb", "j_max": "j_max (mm/s³)", "alpha_max": "α_max (rad)"}
    factors |= {"h_min": "h_min (mm)", "h_max": "h_max (mm)"}
    page.table(
        {
            "spline": list(names),
            **{label: [as_float(plan[n][key]) for n in names] for key, label in factors.items()},
        },
        digits={
            "ka": 3,
            "kb": 3,
            "j_max (mm/s³)": 4,
            "α_max (rad)": 4,
            "h_min (mm)": 1,
            "h_max (mm)": 1,
        },
        left=["spline"],
    )
    page.key(FACTOR_KEY)


FACTOR_KEY = (
    ("ka, kb", "the two node parameters of the B-spline (where its knots sit in time; ka in "
     "(0, 1], kb in [0.5, 1.5]): the planner picks the pair with the smallest j_max"),
    ("uniform", "ka = kb = 1, the path before optimisation"),
    ("j_max", "largest jerk (rate of change of acceleration), mm/s³: lower is smoother"),
    ("α_max", "largest tilt of the hip–ankle line from the vertical (waist comfort), rad"),
    ("h_min, h_max", "smallest and largest hip–ankle distance (joint comfort), mm"),
)  # fmt: skip
"""The key under the factor table."""


def _jerk_figure(page: Page, data: dict) -> None:
    plan = data["plan"]
    t, stored = read_methods(data["methods"])
    drawn = thinned(len(t))
    uniform_jerk, optimum_jerk = stored["uniform"][3][drawn], stored["optimum"][3][drawn]
    fig = new_figure(9.0, 3.6, margins_in=(0.8, 0.55, 0.15, 0.15))
    ax = fig.add_subplot()
    ax.plot(
        t[drawn],
        np.linalg.norm(uniform_jerk, axis=1),
        color="#7f7f7f",
        label="before (ka = kb = 1)",
    )
    ax.plot(
        t[drawn],
        np.linalg.norm(optimum_jerk, axis=1),
        color="#d62728",
        label=f"after (ka = {plan['optimum']['ka']:.2f}, kb = {plan['optimum']['kb']:.2f})",
    )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|j| (mm/s³)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    page.heading("Jerk before and after optimisation (paper Fig. 9)")
    page.figure(fig, "Norm of the 3-D jerk of the uniform and the optimised B-spline.", "jerk")


def _trajectory_figure(page: Page, data: dict) -> None:
    trajectory, model = data["trajectory"], data["model"]
    fig = new_figure(7.5, 6.0, margins_in=(0.1, 0.1, 0.3, 0.1))
    ax = fig.add_subplot(projection="3d")
    drawn = thinned(len(trajectory["t_s"]))
    path = (trajectory[f"{axis}_mm"][drawn] for axis in _AXES)
    ax.plot(*path, color="#d62728")
    points = np.array([model["feature_points"][f"A{i}"] for i in range(1, 8)])
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], color="k", s=14)
    for i, p in enumerate(points[:5], start=1):
        ax.text(p[0], p[1], p[2], f"A{i}", fontsize=8)
    ax.set_xlabel("X (mm)")
    ax.set_ylabel("Y (mm)")
    ax.set_zlabel("Z (mm)")
    page.heading("Optimised training trajectory (paper Fig. 11)")
    page.figure(fig, "Pelvis path of the optimised B-spline relative to A1, subject frame.", "3d")


def _cable_figures(page: Page, data: dict) -> None:
    cables = data["cables"]
    drawn = thinned(len(cables["t_s"]))
    part = {name: values[drawn] for name, values in cables.items()}
    fig = new_figure(9.5, 5.4, margins_in=(0.85, 0.55, 0.15, 0.35), hspace=0.08)
    axes = fig.subplots(2, 1, sharex=True)
    for i in range(1, 5):
        axes[0].plot(part["t_s"], part[f"l{i}_mm"], label=f"cable {i}")
        axes[1].plot(part["t_s"], part[f"f{i}_N"], label=f"cable {i}")
    axes[0].set_ylabel("length (mm)")
    axes[1].set_ylabel("tension (N)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    page.heading("Cable schedule (paper Fig. 12)")
    page.figure(fig, "Cable lengths and tensions over the training trajectory.", "cables")


def _tension_rate_figure(page: Page, data: dict) -> None:
    """df/dt of the four cables, differentiated from cables.csv's (nominal) tensions."""
    cables = data["cables"]
    t = cables["t_s"]
    step = max(1, len(t) // 4000)
    fig = new_figure(9.5, 3.6)
    ax = fig.add_subplot()
    for i in range(1, 5):
        tension = cables[f"f{i}_N"]
        rate = np.gradient(tension, t) if len(t) > 1 else np.zeros_like(tension)
        ax.plot(t[::step], rate[::step], label=f"cable {i}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("df/dt (N/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    page.heading("Cable tension rates")
    page.figure(
        fig,
        "Rate of change of each cable's nominal tension (central differences of cables.csv's "
        "tensions): continuous wherever the pose is smooth, with no jump where a bound binds.",
        "tension-rates",
    )


PLANNING_SECTIONS = (
    _method_figures,
    _factor_figures,
    _jerk_figure,
    _trajectory_figure,
    _cable_figures,
    _tension_rate_figure,
)
"""The sections in page order, each ``section(page, data)``."""


def corner_table(page: Page, data: dict) -> None:
    """Each corner of the amplitude box: its optimum and its cable verdict."""
    plan_corners = data["plan"].get("corners") or []
    cable_corners = data["cables_summary"].get("corners") or []
    if not plan_corners:
        return
    robust = data["cables_summary"].get("robust_verdict") or {}
    page.heading("Corners of the amplitude box (95 % intervals of a'x and a'y)", level=3)
    pairs = list(zip(plan_corners, cable_corners, strict=False))
    optima = [plan.get("optimum") or {} for plan, _ in pairs]
    table = {
        "a'x (mm)": [as_float(plan["ax_mm"]) for plan, _ in pairs],
        "a'y (mm)": [as_float(plan["ay_mm"]) for plan, _ in pairs],
        "ka": [as_float(optimum.get("ka")) for optimum in optima],
        "kb": [as_float(optimum.get("kb")) for optimum in optima],
        "j_max (mm/s³)": [as_float(optimum.get("j_max")) for optimum in optima],
        "α_max (rad)": [as_float(optimum.get("alpha_max")) for optimum in optima],
        "plan feasible": [plan["feasible"] for plan, _ in pairs],
        "cables": [cables["verdict"] for _, cables in pairs],
        "why": [cables.get("reason") or "" for _, cables in pairs],
    }
    page.table(
        table,
        digits={"a'x (mm)": 2, "a'y (mm)": 2, "ka": 2, "kb": 2, "j_max (mm/s³)": 4},
        row_class=["" if verdict == "pass" else "bad" for verdict in table["cables"]],
        left=["cables", "why"],
    )
    if robust.get("verdict"):
        page.paragraph(
            f"Robust verdict {robust['verdict']}: the mean and every corner must pass. Closest "
            f"to a limit: {robust['worst_limit']} at the corner a'x "
            f"{robust['worst_corner']['ax_mm']:.2f}, a'y {robust['worst_corner']['ay_mm']:.2f} mm "
            f"(margin {robust['worst_margin']:.3g}); the schedule written is the mean's.",
            "note",
        )
