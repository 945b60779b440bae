"""A subject's progress page (``results/{subject}/progress.html``): the sessions side by side and,
for each session after the first, whether the waist model changed from the session before it.

The coordinator's question is "did this patient's range change?". Each session's parameters are
means over its kept cycles, and the cycles themselves vary (~10 % per cycle in the demo), so a
difference between two sessions' means is only a change when it exceeds what that variability
allows: the change's 95 % interval is resampled from both sessions' kept cycles
(``scipy.stats.bootstrap``, two independent samples, BCa, 9,999 resamples, a seed from the
subject and the two sessions) and the change counts when the interval excludes zero.
"""

from __future__ import annotations

import hashlib
import itertools
import os
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.figures import new_figure
from waistmodel.outputs import read_json, result_path
from waistmodel.report.page import Page, count_cells, pair_cells

__all__ = ["PARAMETERS", "PROGRESS_KEY", "cycle_values", "progress_page", "session_change"]

PARAMETERS = {
    "amplitude_x_mm": ("a'x", "mm"),
    "amplitude_y_mm": ("a'y", "mm"),
    "omega_hz": ("ω", "Hz"),
}
"""The parameters compared between sessions: model.json key -> (name, unit)."""


def cycle_values(cycles: pd.DataFrame) -> dict[str, np.ndarray]:
    """The kept cycles' own values of :data:`PARAMETERS` (ω per cycle: the mean of its X and Y
    fits, as the model's ω is the mean of the two axes' means)."""
    kept = cycles[cycles["kept"].astype(bool)]
    x = kept[kept["axis"] == "x"].set_index(["trial", "cycle"]).sort_index()
    y = kept[kept["axis"] == "y"].set_index(["trial", "cycle"]).sort_index()
    return {
        "amplitude_x_mm": x["amplitude"].to_numpy(float),
        "amplitude_y_mm": y["amplitude"].to_numpy(float),
        "omega_hz": 0.5 * (x["w_hz"].to_numpy(float) + y["w_hz"].to_numpy(float)),
    }


def session_change(before: np.ndarray, after: np.ndarray, seed: int) -> dict:
    """The change of a mean from one session's cycles to another's: ``change`` (after − before),
    its 95 % interval ``lo``, ``hi`` (bootstrap of both samples, BCa; percentile where BCa is
    degenerate) and ``beyond`` (whether the interval excludes zero: more than the cycles' own
    variability allows)."""
    from scipy import stats

    def difference(a, b, axis=-1):
        return np.mean(b, axis=axis) - np.mean(a, axis=axis)

    change = float(difference(before, after))
    result = None
    for method in ("BCa", "percentile"):
        result = stats.bootstrap(
            (before, after),
            difference,
            n_resamples=9999,
            confidence_level=0.95,
            method=method,
            rng=np.random.default_rng(seed),
        )
        lo, hi = result.confidence_interval
        if np.isfinite(lo) and np.isfinite(hi):
            break
    lo, hi = (float(v) for v in result.confidence_interval)
    return {"change": change, "lo": lo, "hi": hi, "beyond": bool(lo > 0 or hi < 0)}


def _seed(subject: str, first: str, second: str) -> int:
    digest = hashlib.sha256(f"{subject}/{first}->{second}".encode()).hexdigest()
    return int(digest[:8], 16)


def _changes(subject: str, rows: pd.DataFrame, results: Path) -> list[dict]:
    """Each complete session against the complete one before it, per parameter."""
    done = [r for r in rows.itertuples(index=False) if r.status == "complete"]
    values = {}
    for row in done:
        unit = f"{subject}/{row.session}"
        values[row.session] = cycle_values(pd.read_csv(result_path("cycles", results, unit=unit)))
    out = []
    for a, b in itertools.pairwise(done):
        for key in PARAMETERS:
            seed = _seed(subject, a.session, b.session)
            change = session_change(values[a.session][key], values[b.session][key], seed)
            out.append({"from": a.session, "to": b.session, "parameter": key} | change)
    return out


def progress_page(subject: str, rows: pd.DataFrame, results: str | os.PathLike) -> str:
    """A subject's sessions (``rows``: the subject's summary rows, in sheet order) as a table, the
    change between consecutive complete sessions with its 95 % interval, and a figure with each
    session's intervals on axes that start at zero."""
    results = Path(results)
    page = Page(f"Progress — {subject}", f"{len(rows)} sessions, in the order of the sheet")
    if (rows["geometry_status"] == "assumed").any():
        page.verdict(
            False,
            "Robot geometry ASSUMED",
            [
                "the sessions' cable schedules were computed on the default geometry, not a "
                "measured robot; do not drive a robot with them"
            ],
            state="uncertain",
        )
    models = {
        r.session: read_json(result_path("model", results, unit=f"{subject}/{r.session}"))
        for r in rows.itertuples(index=False)
        if r.status == "complete"
    }
    for session, model in models.items():
        for warning in model.get("warnings") or []:
            page.paragraph(f"Warning (session {session}): {warning}", "warning-note")
    page.table(
        _session_table(rows, models),
        left=["session", "trials", "status", "cycles kept", "verdict"],
        links={"session": [f"{s}/report.html" if st == "complete" else None
                           for s, st in zip(rows["session"], rows["status"], strict=True)]},
    )  # fmt: skip
    page.key(PROGRESS_KEY)
    changes = _changes(subject, rows, results)
    page.heading("Did the waist model change between sessions?")
    if changes:
        page.table(
            {
                "sessions": [f"{c['from']} → {c['to']}" for c in changes],
                "parameter": [PARAMETERS[c["parameter"]][0] for c in changes],
                "change": [_signed(c["change"], c["parameter"]) for c in changes],
                "95 % interval": [
                    f"{_signed(c['lo'], c['parameter'])} to {_signed(c['hi'], c['parameter'])}"
                    for c in changes
                ],
                "beyond the cycles' own variability": [
                    "yes: changed" if c["beyond"] else "no" for c in changes
                ],
            },
            left=["sessions", "parameter", "beyond the cycles' own variability"],
            row_class=["warn" if c["beyond"] else "" for c in changes],
        )
        page.paragraph(
            "Change = later session's mean minus the earlier one's, over their kept cycles. Its "
            "95 % interval is a bootstrap of both sessions' kept cycles (scipy.stats.bootstrap, "
            "BCa, 9,999 resamples, seeded from the subject and sessions); a change is beyond the "
            "cycles' own variability when the interval excludes zero.",
            "note",
        )
    else:
        page.paragraph("Fewer than two complete sessions: no change to compare.", "note")
    _figure(page, rows, models)
    return page.html()


PROGRESS_KEY = (
    ("a'x, a'y", "the waist's twisting amplitudes, forward–back and left–right, mm, with their "
     "95 % interval in brackets"),
    ("ω", "twisting frequency, revolutions per second (Hz)"),
    ("cycles kept", "revolutions kept of those found; the rejected ones by reason, each counted "
     "once (see each session's report)"),
    ("ka, kb", "the node parameters of the session's planned training path"),
    ("verdict", "pass when the session's cable schedule keeps every limit of the robot"),
)  # fmt: skip
"""The key under the sessions table."""


def _session_table(rows: pd.DataFrame, models: dict) -> pd.DataFrame:
    """The sessions side by side: one row per session of the sheet."""
    return pd.DataFrame(
        {
            "session": rows["session"],
            "trials": [
                ", ".join((models.get(s) or {}).get("trials") or []) or "—" for s in rows["session"]
            ],
            "status": rows["status"],
            "a'x (mm), 95 %": _with_interval(rows, models, "amplitude_x_mm", 2),
            "a'y (mm), 95 %": _with_interval(rows, models, "amplitude_y_mm", 2),
            "ω (Hz), 95 %": _with_interval(rows, models, "omega_hz", 4),
            "cycles kept": count_cells(
                rows["cycles_kept"], rows["cycles_total"], rows.get("cycles_rejected")
            ),
            "ka, kb": pair_cells(rows["ka"], rows["kb"]),
            "verdict": rows["verdict"].fillna("—"),
        }
    )


def _signed(value: float, key: str) -> str:
    unit = PARAMETERS[key][1]
    digits = 4 if unit == "Hz" else 2
    text = f"{value:+.{digits}f}"
    return f"{'+' + text[1:] if float(text) == 0 else text} {unit}"


def _with_interval(rows: pd.DataFrame, models: dict, key: str, digits: int) -> list[str]:
    out = []
    for row in rows.itertuples(index=False):
        model = models.get(row.session)
        if model is None:
            out.append("—")
            continue
        text = f"{model[key]:.{digits}f}"
        ci = (model.get("ci95") or {}).get(key)
        out.append(text + (f" ({ci[0]:.{digits}f}–{ci[1]:.{digits}f})" if ci else ""))
    return out


def _figure(page: Page, rows: pd.DataFrame, models: dict) -> None:
    fig = new_figure(9.0, 3.4, margins_in=(0.8, 0.55, 0.2, 0.3), wspace=0.3)
    left, right = fig.subplots(1, 2)
    sessions = list(rows["session"])
    x = np.arange(len(sessions))
    for axis, keys in ((left, ("amplitude_x_mm", "amplitude_y_mm")), (right, ("omega_hz",))):
        top = 0.0
        for k, key in enumerate(keys):
            means, low, high, where = [], [], [], []
            for i, session in enumerate(sessions):
                model = models.get(session)
                if model is None:
                    continue
                ci = (model.get("ci95") or {}).get(key) or [model[key], model[key]]
                where.append(i + 0.08 * (k - (len(keys) - 1) / 2))
                means.append(model[key])
                low.append(model[key] - ci[0])
                high.append(ci[1] - model[key])
                top = max(top, ci[1])
            axis.errorbar(where, means, yerr=[low, high], fmt="o-", capsize=4,
                          label=PARAMETERS[key][0])  # fmt: skip
        axis.set_ylim(0, 1.15 * top if top > 0 else 1)  # from zero: a 1 % change looks small
        axis.set_xticks(x, sessions)
        axis.set_xlim(-0.5, len(sessions) - 0.5)
        axis.grid(alpha=0.3)
    left.set_ylabel("amplitude (mm)")
    right.set_ylabel("ω (Hz)")
    left.legend(fontsize=8, loc="lower right")
    page.figure(
        fig,
        "Amplitudes and twisting frequency per session, with their 95 % intervals (axes from "
        "zero, so that the size of a change reads true).",
        "progress",
    )
