"""How far a unit's waist model can be trusted: implausible motion (refused) and an uncertain model
(flagged in the verdict box). Pure: the averaged parameters and intervals in, words out."""

from __future__ import annotations

__all__ = ["implausible_motion", "model_quality"]


def implausible_motion(params: dict, settings: dict) -> str | None:
    """Why the averaged motion cannot be a waist twist, in one line, or None.

    A waist twist spans 100-300 mm (amplitudes a' of 50-150 mm) at a few seconds per revolution;
    ``max_amplitude_mm`` and ``max_twist_hz`` bound it generously. Beyond them the capture is of
    something else (wrong units, wrong markers, another movement), and the plan stage would only
    find its comfort limits broken.

    >>> implausible_motion({"amplitude_x_mm": 300.0, "amplitude_y_mm": 400.0, "omega_hz": 1.26},
    ...                    {"max_amplitude_mm": 200.0, "max_twist_hz": 1.0})[:40]
    "a'x = 300.0 mm, a'y = 400.0 mm at 1.26 H"
    """
    ax, ay, hz = params["amplitude_x_mm"], params["amplitude_y_mm"], params["omega_hz"]
    limit_mm, limit_hz = settings["max_amplitude_mm"], settings["max_twist_hz"]
    broken = []  # each test written so that a NaN is broken (False means refused)
    if not (ax <= limit_mm and ay <= limit_mm):
        broken.append(f"an amplitude above max_amplitude_mm = {limit_mm:g} mm")
    if not hz <= limit_hz:
        broken.append(f"more than max_twist_hz = {limit_hz:g} revolutions per second")
    if not broken:
        return None
    return (
        f"a'x = {ax:.1f} mm, a'y = {ay:.1f} mm at {hz:.2f} Hz is implausible for a waist twist "
        f"({' and '.join(broken)}; a twist spans 100-300 mm at a few seconds per revolution): "
        "check the capture (units, waist markers, the right trial), or raise those limits in the "
        "model settings if this person really moves so"
    )


def model_quality(params: dict, precision: dict, settings: dict) -> dict:
    """The model's quality for the verdict box: kept cycles and interval widths, and whether the
    model is uncertain (fewer kept cycles than ``min_kept_fraction`` of the complete ones, or a 95 %
    interval of a'x or a'y with a half-width above ``max_interval_fraction`` of the amplitude, or
    no interval at all).

    Returns ``{"cycles_kept", "cycles_complete", "kept_fraction", "interval_fraction": {"x", "y"}
    (half-width over the amplitude, None without intervals), "uncertain", "reasons"}``.
    """
    kept, complete = params["cycles_kept"], max(params.get("cycles_complete") or 0, 1)
    kept_fraction = kept / complete
    reasons = []
    if not kept_fraction >= settings["min_kept_fraction"]:  # fail closed: NaN is uncertain
        reasons.append(
            f"{kept} of {complete} complete cycles kept, fewer than min_kept_fraction = "
            f"{settings['min_kept_fraction']:g}"
        )
    widths: dict[str, float | None] = {"x": None, "y": None}
    ci = precision.get("ci95")
    if ci is None:
        reasons.append(f"no 95 % interval ({precision.get('ci95_reason')})")
    else:
        for axis in ("x", "y"):
            lo, hi = ci[f"amplitude_{axis}_mm"]
            mean = params[f"amplitude_{axis}_mm"]
            widths[axis] = (hi - lo) / 2 / mean
        limit = settings["max_interval_fraction"]
        wide = [axis for axis in ("x", "y") if not widths[axis] <= limit]  # NaN: wide
        for axis in wide:
            lo, hi = ci[f"amplitude_{axis}_mm"]
            reasons.append(
                f"a'{axis} 95 % interval {lo:.1f}-{hi:.1f} mm (±{100 * widths[axis]:.0f} %), wider "
                f"than max_interval_fraction = {limit:g}"
            )
    return {
        "cycles_kept": kept,
        "cycles_complete": complete,
        "kept_fraction": kept_fraction,
        "interval_fraction": widths,
        "uncertain": bool(reasons),
        "reasons": reasons,
    }
