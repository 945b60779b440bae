"""The plan stage (``waistmodel plan``): a'x, a'y and H from model.json or the command line ->
the constrained B-spline optimum beside the uniform spline and the point-to-point methods; the
only module of the plan package that knows paths, provenance and CLI text."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from waistmodel.errors import InputError
from waistmodel.outputs import OutputSet, read_json
from waistmodel.plan.compute import compute_plan, corner_plan
from waistmodel.plan.planfile import PLAN_FILES, write_plan_files
from waistmodel.provenance import provenance
from waistmodel.settings import check_param, stage_settings

__all__ = ["check_plan_settings", "plan_text", "run_plan"]


def check_plan_settings(settings: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(settings, dict):
        raise InputError("plan settings must be a dict of the plan section")
    return stage_settings("plan", settings)  # every range from the schema


def plan_text(result: dict[str, Any]) -> str:
    """A readable side-by-side of the methods and the optimum (the plan command's output)."""
    inputs = result["inputs"]
    lines = [
        f"plan: a'x = {inputs['ax_mm']:g} mm, a'y = {inputs['ay_mm']:g} mm, "
        f"H = {inputs['leg_length_mm']:g} mm, T = {result['duration_s']:g} s, "
        f"k_t = {result['kt']:g} (t1 = {result['t1_s']:g} s, t2 = {result['t2_s']:g} s)",
        "",
    ]
    methods = result["methods"]
    names = list(methods)
    width = 26
    header = f"{'':<30}" + "".join(f"{n.replace('_', ' '):>{width}}" for n in names)
    lines.append(header)

    def triple(values: list[float]) -> str:
        return " / ".join(f"{v:.3g}" for v in values)

    rows = [
        ("peak |v| x/y/z (mm/s)", lambda m: triple(m["peak_speed_mm_s"])),
        ("peak |a| x/y/z (mm/s²)", lambda m: triple(m["peak_accel_mm_s2"])),
        ("peak |jerk| x/y/z (mm/s³)", lambda m: triple(m["peak_jerk_mm_s3"])),
        ("j_max = max |jerk| (mm/s³)", lambda m: f"{m['j_max']:.4f}"),
        (
            "|jerk| start / end (mm/s³)",
            lambda m: f"{m['jerk_start_mm_s3']:.3g} / {m['jerk_end_mm_s3']:.3g}",
        ),
        (
            "passes A1…A7",
            lambda m: (
                "yes"
                if m["passes_feature_points"]
                else f"no ({m['feature_point_error_mm']:.2g} mm)"
            ),
        ),
    ]
    for label, cell in rows:
        lines.append(f"{label:<30}" + "".join(f"{cell(methods[n]):>{width}}" for n in names))
    lines.append("")
    for key, title in (
        ("uniform", "uniform (ka = kb = 1)"),
        ("optimum", f"optimum (grid step {result['grid']['step']:g})"),
        ("refined", "refined (local, 100x finer)"),
    ):
        r = result[key]
        lines.append(
            f"{title:<30} ka = {r['ka']:.4g}, kb = {r['kb']:.4g}: j_max = {r['j_max']:.5g} mm/s³, "
            f"α_max = {r['alpha_max']:.4f} rad, h = {r['h_min']:.2f}…{r['h_max']:.2f} mm"
            + ("" if r["feasible"] else "  (violates the constraints)")
        )
    grid = result["grid"]
    c = result["constraints"]
    lines.append(
        f"grid: {grid['points']} (ka, kb) points, {grid['invalid_skipped']} with non-increasing "
        f"knots skipped, {grid['valid']} evaluated, {grid['feasible']} feasible under "
        f"{c['h_lo_mm']:g} <= h <= {c['h_hi_mm']:g} mm, α <= {c['alpha_max_rad']:.4g} rad"
    )
    return "\n".join(lines)


def _corners(model: dict, values: dict, sources: dict, settings: dict) -> dict[str, Any]:
    """The optimum at the four corners of the amplitude box (the model's 95 % intervals of a'x
    and a'y): ``corners`` (a'x low/high x a'y low/high), or none and ``corners_reason``."""
    ci = model.get("ci95")
    if ci is None or any(sources[k] == "argument" for k in ("ax_mm", "ay_mm")):
        why = model.get("ci95_reason") or "no intervals: the amplitudes were given directly"
        return {"corners": [], "corners_reason": why}
    leg = float(values["leg_length_mm"])
    corners = [
        corner_plan(ax, ay, leg, settings)
        for ax in ci["amplitude_x_mm"]
        for ay in ci["amplitude_y_mm"]
    ]
    return {"corners": corners, "corners_reason": None}


def run_plan(
    ax_mm: float | None,
    ay_mm: float | None,
    leg_length_mm: float | None,
    model_path: str | os.PathLike | None,
    out_dir: str | os.PathLike | None,
    settings: dict[str, Any],
) -> dict[str, Any]:
    """The plan stage: the constrained B-spline optimum, the uniform spline and the p2p methods.

    a'x, a'y and H come from ``model_path`` (model.json) unless given explicitly. With ``out_dir``
    writes plan.json, trajectory.parquet and grid.parquet there (all or nothing).
    """
    model: dict[str, Any] = {}
    if model_path is not None:
        model = read_json(model_path)
    values = {}
    sources = {}
    for name, given, key in (
        ("ax_mm", ax_mm, "amplitude_x_mm"),
        ("ay_mm", ay_mm, "amplitude_y_mm"),
        ("leg_length_mm", leg_length_mm, "leg_length_mm"),
    ):
        if given is not None:
            values[name], sources[name] = given, "argument"
        elif model.get(key) is not None:
            values[name], sources[name] = model[key], f"{model_path}:{key}"
    missing = [n for n in ("ax_mm", "ay_mm", "leg_length_mm") if n not in values]
    if missing:
        where = f"{model_path} has no " if model_path is not None else "no --model and no "
        flags = {"ax_mm": "--ax", "ay_mm": "--ay", "leg_length_mm": "--leg-length"}
        raise InputError(
            f"{where}{', '.join(missing)}; give --model results/<subject>/model.json "
            f"or {', '.join(flags[n] for n in missing)}"
        )
    for name, value in values.items():
        check_param(f"{name} ({sources[name]})", value, "mm", exclusiveMinimum=0)
    settings = check_plan_settings(settings)
    result = compute_plan(
        float(values["ax_mm"]), float(values["ay_mm"]), float(values["leg_length_mm"]), settings
    )
    result["inputs"]["sources"] = sources
    result.update(_corners(model, values, sources, settings))
    result = {"subject": model.get("subject"), **result}
    inputs = {"model": model_path} if model_path is not None else {}
    result["provenance"] = provenance(inputs=inputs, settings=settings)
    files_out = {}
    if out_dir is not None:
        meta = {"subject": result["subject"], "provenance": result["provenance"]}
        with OutputSet(out_dir) as files:
            write_plan_files(files, result, meta)
        files_out = {name: Path(out_dir) / file for name, file in PLAN_FILES.items()}
    public = {k: v for k, v in result.items() if not k.startswith("_")}
    return {**public, "files_in": inputs, "files_out": files_out, "text": plan_text(result)}
