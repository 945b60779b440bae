"""The running waist model of a live check: the batch stages' functions on what has arrived.

Each update runs the ingest stage's pelvis algorithm
(:func:`~waistmodel.ingest.pelvis.compute_pelvis`: gap filling, the zero-lag low-pass, the
standing phase, the subject frame) and the model stage's segmentation
(:func:`~waistmodel.model.features.segment_trial`) on every frame so far, both vectorised; it
fits only the cycles whose samples changed since the last update (a cache keyed by the cycle's
X or Y samples: a new complete cycle, the one in progress, the last ones while the low-pass
settles), then judges the per-cycle table (:func:`~waistmodel.model.features.judge_pooled`) and
bootstraps the kept cycles (:func:`~waistmodel.model.uncertainty.bootstrap_intervals`, again only
when they changed). So the answer is the batch model of the recording, and an update costs a few
cycle fits however long the trial has run.
"""

from __future__ import annotations

import hashlib
import time

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture
from waistmodel.ingest.pelvis import WAIST_SPAN_MM, StaticFrame, compute_pelvis, marker_span
from waistmodel.model.features import (
    centre_spread,
    cycle_spans,
    feature_points,
    judge_pooled,
    segment_trial,
    trial_fits,
)
from waistmodel.model.fourier import FIT_COLUMNS, fit_cycles
from waistmodel.model.quality import implausible_motion, model_quality
from waistmodel.model.uncertainty import (
    bootstrap_intervals,
    cycles_needed,
    kept_cycle_values,
    unit_seed,
)

__all__ = [
    "REFIT_BUDGET",
    "SETTLE_S",
    "LiveModel",
    "PelvisTrack",
    "interval_within",
    "unit_problem",
]

_PATH_POINTS = 800  # the page draws the path through at most this many samples
REFIT_BUDGET = 1  # the newest cycles, refitted whenever their samples change (but see below)
_BOUND_SLACK_S = 0.005  # between exact updates a fit stands while its bounds move this little
_IN_PROGRESS_REFIT_S = 0.5  # between exact updates the cycle in progress is refitted this often
_TRACK_COLUMNS = ("frame", "X_mm", "Y_mm", "standing", "filled")  # what the model reads
SETTLE_S = 6.0  # the pelvis of a frame this far from both ends of a window is the whole trial's


def interval_within(interval: list[float] | None, mean: float, fraction: float) -> bool:
    """True only when the interval lies within ±``fraction`` of ``mean`` (NaN or None: False).

    >>> interval_within([98.5, 101.9], 100.0, 0.02), interval_within([97.0, 101.0], 100.0, 0.02)
    (True, False)
    """
    if interval is None:
        return False
    low, high = interval
    return bool(low >= mean * (1 - fraction) and high <= mean * (1 + fraction) and mean > 0)


def unit_problem(capture: Capture, waist_roles: dict[str, str]) -> str | None:
    """Why the waist markers' size rules out the stream's units (as the pelvis stage judges a
    file: their span must be 100-600 mm), or None; judged once 2 s have arrived."""
    index = {label: i for i, label in enumerate(capture.labels)}
    waist = capture.points_mm[:, [index[label] for label in waist_roles.values()], :]
    span = marker_span(waist)
    low, high = WAIST_SPAN_MM
    if not np.isfinite(span) or low <= span <= high:
        return None
    hint = ""
    if low <= span * 1000 <= high:
        hint = "metres streamed with a millimeters unit? "
    elif low <= span / 1000 <= high:
        hint = "millimetres streamed with a meters unit? "
    return (
        f"the four waist markers span {span:.3g} mm, implausible for an adult pelvis "
        f"(150-450 mm); {hint}check the unit in the stream's channel metadata"
    )


class PelvisTrack:
    """The pelvis stage (:func:`~waistmodel.ingest.pelvis.compute_pelvis`) of a growing
    capture, at a cost that does not grow with it.

    Until the standing phase is over and :data:`SETTLE_S` has passed since, it runs on every
    frame. Then the subject frame, the vertical, the standing time and H are those of that run,
    kept as a :class:`~waistmodel.ingest.pelvis.StaticFrame`, and each update runs the same
    function on a window: the last frames back to :data:`SETTLE_S` before the first frame not yet
    settled. Gap filling, the rigid rebuild (at most ``max_rebuild_s``, with ±2 s of frames about
    the gap) and the zero-lag low-pass reach no further than that, so a frame that far from both
    window ends gets the value the whole trial gives (the filter's memory has decayed below the
    last bit of a double); those frames are kept and never computed again.
    """

    def __init__(self, waist_roles: dict[str, str], leg_roles: dict[str, str], settings: dict):
        self.waist_roles, self.leg_roles, self.settings = waist_roles, leg_roles, settings
        self.frame: StaticFrame | None = None
        self.meta: dict | None = None
        self._settled: dict[str, np.ndarray] = {}
        self._done = 0  # table rows [0, _done) are settled
        self._row0 = 0  # the capture frame of table row 0 (the frames trimmed at the start)

    def _window(self, capture: Capture, start: int) -> Capture:
        return Capture(
            path=capture.path,
            format=capture.format,
            rate_hz=capture.rate_hz,
            units=capture.units,
            labels=capture.labels,
            prefix=capture.prefix,
            first_frame=capture.first_frame + start,
            time_s=capture.time_s[start:],
            points_mm=capture.points_mm[start:],
        )

    def update(self, capture: Capture) -> tuple[pd.DataFrame, dict]:
        """The pelvis table (the columns the model reads: frame, X_mm, Y_mm, standing, filled)
        and metadata of the frames of ``capture`` the pelvis stage gives (its edges trimmed to
        the frames with every waist marker, as it trims a file's; InputError as the pelvis
        stage's, while what has arrived cannot give one yet). Table rows, not capture frames,
        are what is settled: row 0 is the first frame the stage kept."""
        settle = round(SETTLE_S * capture.rate_hz)
        if self.frame is None:
            result = compute_pelvis(capture, self.waist_roles, self.leg_roles, None, self.settings)
            columns = {k: result.columns[k] for k in _TRACK_COLUMNS}
            meta, rows = result.meta, columns["frame"].size
            standing = np.flatnonzero(columns["standing"])
            if standing.size and rows - standing[-1] > settle + capture.rate_hz:
                frame = meta["subject_frame"]
                self.frame = StaticFrame(
                    origin_mm=frame["origin_mm"],
                    rotation=frame["rotation"],
                    up_lab=frame["up_lab"],
                    standing_s=meta["standing_s"],
                    leg_length_mm=meta["leg_length_mm"],
                )
                self.meta = meta
                self._row0 = int(columns["frame"][0] - capture.first_frame)
                self._keep(columns, 0, rows - settle)
            return pd.DataFrame(columns), meta
        start = max(0, self._row0 + self._done - settle)  # the window's first capture frame
        result = compute_pelvis(
            self._window(capture, start),
            self.waist_roles,
            self.leg_roles,
            None,
            self.settings,
            self.frame,
        )
        wanted = capture.first_frame + self._row0 + self._done  # the first row not settled
        first = int(np.searchsorted(result.columns["frame"], wanted))
        if first >= result.columns["frame"].size or result.columns["frame"][first] != wanted:
            first = result.columns["frame"].size  # the window's trim reaches past it: no news
        news = {k: result.columns[k][first:] for k in _TRACK_COLUMNS}
        rows = self._done + news["frame"].size
        fresh = news | {"standing": np.zeros(news["frame"].size, dtype=bool)}  # long over
        columns = {k: np.concatenate([self._settled[k][: self._done], fresh[k]]) for k in fresh}
        self._keep(news, self._done, rows - settle)
        meta = self.meta | {
            "n_frames": rows,
            "filled_samples": int(columns["filled"].sum()),
            "leg_length_source": self.meta["leg_length_source"],
        }
        return pd.DataFrame(columns), meta

    def _keep(self, columns: dict[str, np.ndarray], offset: int, upto: int) -> None:
        """Store the settled frames [_done, upto) of ``columns`` (whose row 0 is frame
        ``offset``), growing the store by doubling."""
        if upto <= self._done:
            return
        rows = slice(self._done - offset, upto - offset)
        for key, values in columns.items():
            store = self._settled.get(key)
            if store is None or store.shape[0] < upto:
                size = max(upto, 2 * (0 if store is None else store.shape[0]), 1024)
                grown = np.zeros(size, dtype=values.dtype)
                if store is not None:
                    grown[: self._done] = store[: self._done]
                store = self._settled[key] = grown
            store[self._done : upto] = values[rows]
        self._done = upto


class LiveModel:
    """The batch model of the frames so far, recomputed incrementally (module docstring).

    ``precision``: the target half-width of both amplitudes' 95 % intervals, a fraction of each.
    """

    def __init__(
        self,
        waist_roles: dict[str, str],
        leg_roles: dict[str, str],
        ingest_settings: dict,
        model_settings: dict,
        subject: str,
        precision: float,
    ):
        self.waist_roles = waist_roles
        self.leg_roles = leg_roles
        self.ingest_settings = ingest_settings
        self.settings = model_settings
        self.subject = subject
        self.precision = precision
        self.seed = unit_seed(subject, None)
        self.pelvis = PelvisTrack(waist_roles, leg_roles, ingest_settings)
        self._fits: dict[tuple[str, bytes], dict] = {}
        self._boot: tuple | None = None
        self._last: dict[str, dict] = {}
        self._judged: tuple[bytes, dict] | None = None
        self.fitted_cycles = 0  # cycle fits run so far (the cost the cache saves)
        self.timings_s: dict[str, float] = {}

    def _fit(self, axis: str, values: np.ndarray, spans, rate_hz: float, exact: bool):
        """The fits of every cycle of one axis, fitting only the segments not seen before.

        With ``exact`` False (a status between decisions) an older cycle (before the
        :data:`REFIT_BUDGET` newest) keeps the fit it had while its bounds stay within 5 ms (at
        least two frames) of the samples fitted (the twist centre moves a little with each
        sample, and so do the boundaries), and the cycle in progress keeps its fit for up to half
        a second. Returns the table and the number of cycles left stale.
        """
        keys = [
            (axis, hashlib.blake2b(values[a:b].tobytes(), digest_size=16).digest())
            for a, b in spans
        ]
        todo = [k for k, key in enumerate(keys) if key not in self._fits]
        previous = self._last.get(axis, {})
        now = time.perf_counter()
        stale, kept_from = {}, {}
        slack = max(2, round(_BOUND_SLACK_S * rate_hz))
        if not exact:
            for k in todo:
                old = previous.get(k)  # (start, stop of the samples fitted, row, when fitted)
                if old is None or abs(old[0] - spans[k][0]) > slack:
                    continue
                older = k < len(spans) - REFIT_BUDGET and abs(old[1] - spans[k][1]) <= slack
                recent = k == len(spans) - 1 and now - old[3] < _IN_PROGRESS_REFIT_S
                if older or recent:  # the cycle in progress: refitted twice a second
                    stale[k] = old[2] | {"N": spans[k][1] - spans[k][0]}
                    kept_from[k] = old
        todo = [k for k in todo if k not in stale]
        if todo:
            table = fit_cycles([values[spans[k][0] : spans[k][1]] for k in todo], rate_hz=rate_hz)
            for k, row in zip(todo, table.to_dict("records"), strict=True):
                self._fits[keys[k]] = row
            self.fitted_cycles += len(todo)
        live = set(keys)
        self._fits = {key: row for key, row in self._fits.items() if key in live or key[0] != axis}
        rows = [stale.get(k) or self._fits[key] for k, key in enumerate(keys)]
        self._last[axis] = {
            k: kept_from.get(k) or (a, b, rows[k], now) for k, (a, b) in enumerate(spans)
        }
        table = pd.DataFrame(rows, columns=list(FIT_COLUMNS))
        table["N"] = table["N"].astype(int)
        return table, len(stale)

    def _intervals(self, values: pd.DataFrame, kept: tuple, exact: bool) -> dict:
        """The bootstrap of the kept cycles; with ``exact`` False the last one is reused while
        the same cycles are kept and less than a second has passed."""
        key = values.to_numpy(float).tobytes()
        now = time.perf_counter()
        if self._boot is not None and (
            self._boot[0] == key
            or (not exact and self._boot[1] == kept and now - self._boot[2] < 1.0)
        ):
            return self._boot[3]
        self._boot = (key, kept, now, bootstrap_intervals(values, self.seed))
        return self._boot[3]

    def update(self, capture: Capture, exact: bool = True) -> dict:
        """The state after the frames of ``capture``: ``stage`` ("waiting" with ``reason`` when
        a batch stage refuses what has arrived so far, e.g. no cycle yet; else "model"), the
        counts, the model in model.json's keys, ``enough`` and ``more_cycles``, and ``exact``.

        ``exact`` False (the status between decisions) may keep stale fits and intervals (see
        :meth:`_fit`, :meth:`_intervals`); a stop is decided, and the final model computed, with
        ``exact`` True: the batch model of the frames.
        """
        clock = time.perf_counter()
        state: dict = {"frames": capture.n_frames, "rate_hz": capture.rate_hz}
        try:
            table, meta = self.pelvis.update(capture)
        except InputError as exc:
            return state | {"stage": "waiting", "reason": _reason(exc), "path": None}
        self.timings_s["pelvis"] = time.perf_counter() - clock
        state["path"] = _path_points(table)
        state["standing_s"] = meta["standing_s"]
        try:
            seg, x, y = segment_trial(table, capture.rate_hz, self.settings, "stream")
        except InputError as exc:
            return state | {"stage": "waiting", "reason": _reason(exc)}
        spans = cycle_spans(seg)
        fitted, stale = {}, 0
        for axis, values in (("x", x), ("y", y)):
            fitted[axis], left = self._fit(axis, values, spans, capture.rate_hz, exact)
            stale += left
        self.timings_s["fits"] = time.perf_counter() - clock
        state["exact"] = exact and stale == 0
        state["cycles_found"] = len(spans)
        state["cycles_complete"] = seg.n_complete
        signature = b"".join(
            fitted[a][["a0", "a1", "b1", "w"]].to_numpy().tobytes() for a in ("x", "y")
        )
        if not exact and self._judged is not None and self._judged[0] == signature:
            # no fit changed (the cycle in progress keeps its fit for half a second): the
            # judgments and the model of the last update stand until the next refit
            return state | self._judged[1] | {"exact": False}
        trial = trial_fits(seg, fitted, capture.rate_hz)
        try:
            cycles, params = judge_pooled([trial], self.settings, "stream")
        except InputError as exc:
            return state | {"stage": "waiting", "reason": _reason(exc)}
        judged = self._model_state(cycles, params, meta, exact and not stale)
        self._judged = (signature, judged)
        self.timings_s["update"] = time.perf_counter() - clock
        return state | judged

    def _model_state(self, cycles: pd.DataFrame, params: dict, meta: dict, exact: bool) -> dict:
        """What the coordinator sees, from the judged cycles (the model stage's steps)."""
        values = kept_cycle_values(cycles)
        kept = tuple(cycles.loc[cycles["kept"].astype(bool) & (cycles["axis"] == "x"), "cycle"])
        precision = self._intervals(values, kept, exact)
        quality = model_quality(params, precision, self.settings)
        implausible = implausible_motion(params, self.settings)
        spread = centre_spread(cycles, min(params["amplitude_x_mm"], params["amplitude_y_mm"]))
        leg = meta.get("leg_length_mm")
        points = None
        if leg:
            try:
                points = feature_points(params["amplitude_x_mm"], params["amplitude_y_mm"], leg)
            except InputError:
                points = None
        rejected = [
            {"trial": r.trial, "cycle": int(r.cycle), "axis": r.axis, "reason": r.reason}
            for r in cycles.itertuples(index=False)
            if not r.kept_on_axis
        ]
        model = {
            "subject": self.subject,
            "rate_hz": float(meta["rate_hz"]),
            **{k: v for k, v in params.items() if k != "segmentation"},
            "period_s": 1.0 / params["omega_hz"],
            "leg_length_mm": leg,
            "leg_length_source": meta.get("leg_length_source"),
            "h1_mm": None if points is None else float(points["A2"][2]),
            "h2_mm": None if points is None else float(points["A3"][2]),
            "feature_points": None
            if points is None
            else {name: point.tolist() for name, point in points.items()},
            **precision,
            "trials": ["1"],
            "excluded_cycles": {},
            "centre_spread": spread,
            "quality": quality,
            "rejected": rejected,
            "segmentation": params["segmentation"],
        }
        ci = precision["ci95"] or {}
        within = {
            axis: interval_within(
                ci.get(f"amplitude_{axis}_mm"), params[f"amplitude_{axis}_mm"], self.precision
            )
            for axis in ("x", "y")
        }
        kept = params["cycles_kept"]
        enough = bool(
            within["x"]
            and within["y"]
            and kept >= self.settings["min_cycles"]
            and not quality["uncertain"]
            and implausible is None
        )
        needed = cycles_needed(values, self.precision)
        target = max([self.settings["min_cycles"], *[n for n in needed.values() if n]])
        more = 0 if enough else max(1, target - kept)
        return {
            "stage": "model",
            "reason": implausible,
            "model": model,
            "cycles": cycles,
            "within": within,
            "enough": enough,
            "more_cycles": more,
            "cycles_target": target,
        }


def _reason(exc: InputError) -> str:
    """A batch stage's refusal without its file name (the stream is not a file)."""
    text = str(exc)
    head, sep, rest = text.partition(": ")
    return rest if sep and head.startswith("stream") else text


def _path_points(table: pd.DataFrame) -> list[list[float]]:
    """The pelvis path in the subject frame (X, Y mm), through at most ``_PATH_POINTS`` samples."""
    step = max(1, -(-len(table) // _PATH_POINTS))
    xy = np.column_stack(
        [table["X_mm"].to_numpy(float)[::step], table["Y_mm"].to_numpy(float)[::step]]
    )
    return np.round(xy[np.isfinite(xy).all(axis=1)], 1).tolist()
