"""Marker files written as capture systems write them (``.csv``, ``.trc`` in the Motion Analysis
Cortex layout, ``.c3d`` with ezc3d), in mm with NaN gaps: the demo cohort's files and the test
suite's."""

from __future__ import annotations

import os
from pathlib import Path

import ezc3d
import numpy as np
import pandas as pd

from waistmodel.errors import InputError

__all__ = ["write_trial"]


def write_trial(path: str | os.PathLike, time_s, labels, points_mm, *, prefix=None) -> Path:
    """Write a marker file in the format its extension names (.csv, .trc or .c3d); mm, NaN gaps."""
    path = Path(path)
    points_mm = np.asarray(points_mm, dtype=float)
    shown = [f"{prefix}:{lab}" if prefix else lab for lab in labels]
    suffix = path.suffix.lower()
    rate_hz = 1.0 / float(np.median(np.diff(time_s)))
    if suffix == ".csv":
        columns = {"time": np.round(time_s, 9)}
        for m, lab in enumerate(shown):
            for a, axis in enumerate("xyz"):
                columns[f"{lab}_{axis}"] = np.round(points_mm[:, m, a], 4)
        pd.DataFrame(columns).to_csv(path, index=False, na_rep="", lineterminator="\n")
    elif suffix == ".trc":
        _write_trc(path, time_s, shown, points_mm, rate_hz)
    elif suffix == ".c3d":
        c3d = ezc3d.c3d()
        c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = shown
        c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
        data = np.ones((4, len(shown), time_s.size))
        data[:3] = np.transpose(points_mm, (2, 1, 0))
        c3d["data"]["points"] = data
        residuals = np.where(np.isnan(points_mm[..., 0]).T, -1.0, 0.5)[None]
        c3d["data"]["meta_points"]["residuals"] = residuals
        c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7, len(shown), time_s.size), bool)
        c3d.write(str(path))
    else:
        raise InputError(f"{path}: cannot write extension {suffix!r}; use .csv, .trc or .c3d")
    return path


def _write_trc(path: Path, time_s, labels, points_mm, rate_hz: float) -> None:
    """Motion Analysis Cortex TRC layout: tab separated, empty cells where missing."""
    n, m = time_s.size, len(labels)
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{rate_hz:.2f}\t{rate_hz:.2f}\t{n}\t{m}\tmm\t{rate_hz:.2f}\t1\t{n}",
        "Frame#\tTime\t" + "\t\t\t".join(labels) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, m + 1)),
        "",
    ]
    body = pd.DataFrame(points_mm.reshape(n, 3 * m)).round(5)
    body.insert(0, "time", np.round(time_s, 5))
    body.insert(0, "frame", np.arange(1, n + 1))
    with open(path, "w", encoding="utf-8", newline="") as handle:
        handle.write("\r\n".join(head) + "\r\n")
        body.to_csv(handle, sep="\t", header=False, index=False, na_rep="", lineterminator="\r\n")
