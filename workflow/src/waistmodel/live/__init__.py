"""The live check (``waistmodel live``, ``waistmodel demo-stream``): the waist model computed
while a Lab Streaming Layer MoCap stream plays, answering "may the volunteer stop?".

Modules: :mod:`~waistmodel.live.stream` (the stream's layout from its metadata),
:mod:`~waistmodel.live.recorder` (samples on frames; Motion-BIDS), :mod:`~waistmodel.live.model`
(the batch stages' functions, incrementally), :mod:`~waistmodel.live.status` (the status line and
the page), :mod:`~waistmodel.live.session` (the loop) and :mod:`~waistmodel.live.player` (a file
played as a stream). pylsl is imported only where a stream is opened.
"""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path

from waistmodel.cohort import SHEET_COLUMNS, SUBJECT_ID
from waistmodel.errors import InputError
from waistmodel.live.model import LiveModel
from waistmodel.live.status import ENOUGH, status_record, write_page
from waistmodel.outputs import to_jsonable
from waistmodel.settings import check_param, stage_settings

__all__ = ["EXIT_STATUS", "run_demo_stream", "run_live", "sheet_row"]

EXIT_STATUS = {"precise": 0, "max_duration": 1, "stream_lost": 1, "interrupted": 130}
_MODEL_KEYS_DROPPED = ("cycles",)


def sheet_row(subject: str, raw: str, mapping: dict | None, notes: str) -> str:
    """The cohort sheet row (tab separated, :data:`~waistmodel.cohort.SHEET_COLUMNS`) of a live
    recording, below its header line."""
    cells = {"subject": subject, "raw": raw, "notes": notes}
    if mapping:
        cells["markers"] = ",".join(f"{role}={label}" for role, label in mapping.items())
    return "\t".join(SHEET_COLUMNS) + "\n" + "\t".join(cells.get(c, "") for c in SHEET_COLUMNS)


def _check_arguments(subject: str, precision: float, max_duration_s: float | None) -> None:
    if not (len(subject) <= 64 and SUBJECT_ID.fullmatch(subject) and subject[0].isalnum()):
        raise InputError(
            f"--subject {subject!r}: use at most 64 letters, digits, '_' or '-', starting with a "
            "letter or digit"
        )
    check_param("--precision", precision, "", exclusiveMinimum=0, maximum=0.5)
    if max_duration_s is not None:
        check_param("--max-duration", max_duration_s, "s", exclusiveMinimum=0)


def _final_model(state: dict) -> dict | None:
    if state.get("stage") != "model":
        return None
    return {k: v for k, v in state["model"].items() if k not in _MODEL_KEYS_DROPPED}


def run_live(
    stream: str,
    subject: str,
    out_dir: str | os.PathLike,
    mapping: dict[str, str] | None = None,
    precision: float = 0.02,
    max_duration_s: float | None = None,
    page: str | os.PathLike | None = None,
    ingest_settings: dict | None = None,
    model_settings: dict | None = None,
    show: bool = True,
) -> dict:
    """``waistmodel live``: model the MoCap stream ``stream`` while it plays; stop when both
    amplitudes' 95 % intervals are within ±``precision`` (with at least ``min_cycles`` kept and
    no uncertainty flag), at ``max_duration_s``, on Ctrl-C or when the stream is lost; keep the
    recording (Motion-BIDS), ``live.json`` and the sheet row. ``exit_status`` is 0 only for
    ``precise``."""
    from waistmodel.live.session import check_out_dir, open_stream, record_live, roles_of

    _check_arguments(subject, precision, max_duration_s)
    out = Path(out_dir)
    check_out_dir(out, subject)
    ingest_settings = stage_settings("ingest", ingest_settings)
    model_settings = stage_settings("model", model_settings)
    inlet, layout, about = open_stream(stream)
    waist_roles, leg_roles = roles_of(layout, mapping)
    model = LiveModel(waist_roles, leg_roles, ingest_settings, model_settings, subject, precision)
    page_path = None if page is None else Path(page)
    if page_path is not None:
        page_path.parent.mkdir(parents=True, exist_ok=True)
    try:
        run = record_live(
            inlet, layout, model, max_duration_s=max_duration_s, page=page_path, show=show
        )
    except InputError as exc:
        raise InputError(f"{exc} (nothing recorded was kept)") from None
    finally:
        inlet.close_stream()
    run["waist_markers"] = waist_roles
    recording = run["recording"]
    recording.finish()
    capture = recording.capture()
    state = model.update(capture) if capture is not None else run["state"]
    if run["stop_reason"] == "precise" and not state.get("enough"):
        run["stop_reason"] = "max_duration"  # cannot happen: the last update decided
    return _keep(out, subject, mapping, stream, about, layout, run, state, page_path, precision)


def _keep(out, subject, mapping, stream, about, layout, run, state, page_path, precision) -> dict:
    """Write the recording, live.json and the final page; the command's result."""
    recording = run["recording"]
    out.mkdir(parents=True, exist_ok=True)
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    stop = run["stop_reason"]
    paths = (
        recording.save(out, subject, {"RecordingType": "continuous"}) if recording.n_frames else {}
    )
    model = _final_model(state)
    words = f"live check {when}: {stop}"
    if model:
        words += f", {model['cycles_kept']} of {model['cycles_total']} cycles kept"
    raw = str(paths.get("motion", ""))
    row = sheet_row(subject, raw, mapping, words)
    record = {
        "stop_reason": stop,
        "elapsed_s": run["elapsed_s"],
        "samples": recording.samples,
        "frames": recording.n_frames,
        "rate_hz": recording.rate_hz,
        "precision": precision,
        "enough": bool(state.get("enough")),
        "stream": about
        | {"markers": list(layout.labels), "units": layout.units}
        | {"nominal_srate": layout.rate_hz, "channel_count": layout.channel_count}
        | {"ignored_channels": [k + 1 for k in layout.ignored_channels]},
        "waist_markers": run["waist_markers"],
        "gaps": recording.gaps,
        "waiting_reason": None if model else state.get("reason"),
        "model": model,
        "latency": run["latency"],
        "recording": {k: str(v) for k, v in paths.items()},
        "sheet_row": row.splitlines()[-1],
    }
    (out / "live.json").write_text(json.dumps(to_jsonable(record), indent=2) + "\n", "utf-8")
    if page_path is not None:
        final = status_record(state, run["elapsed_s"], recording.samples, layout.name, stop)
        write_page(page_path, final, state.get("path"), final=True)
    head = {
        "precise": ENOUGH,
        "max_duration": "stopped at --max-duration before the model was precise enough",
        "stream_lost": "the stream was lost (no sample for a few seconds); the samples "
        "received are kept",
        "interrupted": "interrupted; the samples received are kept",
    }[stop]
    if model:
        summary = (
            f"{model['cycles_kept']} of {model['cycles_total']} cycles kept; a'x = "
            f"{model['amplitude_x_mm']:.2f} mm, a'y = {model['amplitude_y_mm']:.2f} mm"
        )
    else:
        summary = f"no model yet ({state.get('reason')})"
    text = (
        f"{subject}: {head}; {summary}; {recording.samples} samples in "
        f"{run['elapsed_s']:.1f} s -> {out}\nsheet row (paste into the cohort sheet):\n{row}"
    )
    return {
        "subject": subject,
        "stop_reason": stop,
        "exit_status": EXIT_STATUS[stop],
        "reason": None if stop == "precise" else head,
        "live": str(out / "live.json"),
        "model": model,
        "latency": run["latency"],
        "text": text,
    }


def run_demo_stream(
    file: str | os.PathLike,
    name: str = "waistmodel-demo",
    speed: float = 1.0,
    irregular: bool = False,
    unit: str = "mm",
    wait_s: float = 60.0,
) -> dict:
    """``waistmodel demo-stream``: play a marker file (anything ``ingest`` reads) as an LSL
    MoCap stream."""
    from waistmodel.ingest.readers import read_capture
    from waistmodel.live.player import play

    check_param("--speed", speed, "", exclusiveMinimum=0, maximum=1000)
    capture = read_capture(file)
    sent = play(capture, name, speed, irregular=irregular, unit=unit, wait_s=wait_s)
    return sent | {
        "text": f"played {sent['samples']} samples of {file} as stream {name!r} "
        f"({speed:g}x, {sent['seconds']:.1f} s)"
    }
