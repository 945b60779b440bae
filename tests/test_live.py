"""The live check (``waistmodel live``) on loopback LSL streams: precise stop, the live model equal
to the batch model of its saved recording, max duration, a lost stream and one that comes back,
bad streams, a planted bad cycle, the page in headless Chromium; and the stream layout rules.

Every stream stays on this machine: ``live_env`` sets ``LSLAPICFG`` to ``lsl_loopback.cfg`` before
pylsl is imported (subprocesses inherit it). Streams play 10-20 times faster than real time.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

import live_env  # LSLAPICFG: loopback only (pylsl is imported later, lazily)
from headless import chromium, needs_chromium
from waistmodel.errors import InputError
from waistmodel.ingest.pelvis import compute_pelvis
from waistmodel.ingest.readers import read_capture
from waistmodel.ingest.stage import run_ingest
from waistmodel.labels import find_leg_roles, find_waist_roles
from waistmodel.live import run_live
from waistmodel.live.model import PelvisTrack
from waistmodel.live.player import play
from waistmodel.live.recorder import Recording
from waistmodel.live.stream import stream_layout
from waistmodel.model.stage import run_model
from waistmodel.settings import stage_settings

QUIET = {"show": False}


def _name(tag: str) -> str:
    return f"wm-test-{tag}-{uuid.uuid4().hex[:8]}"


def _steady(**changes):
    """A trial whose amplitudes vary little (±2 % is reached in a few cycles), 100 Hz, with a
    vendor prefix and extra markers; one cycle planted off-centre (a bad cycle)."""
    options = {"n_cycles": 24, "amplitude_cv": 0.02, "period_cv": 0.02, "extra_markers": 6}
    options |= {"prefix": "Sub07", "jump_cycle": 3, "centre_walk_mm": 0.3} | changes
    return live_env.synthetic_capture(**options)


def _batch(live_out: Path, subject: str, tmp: Path) -> dict:
    """ingest + model of the saved recording (the workflow's stages)."""
    motion = next(live_out.glob("sub-*/motion/*_motion.tsv"))
    run_ingest(motion, tmp / "ingest", subject=subject)
    return run_model(tmp / "ingest") | {
        "json": json.loads((tmp / "ingest" / "model.json").read_text("utf-8"))
    }


def _kept(model: dict) -> set[int]:
    rejected = {r["cycle"] for r in model["rejected"]}
    return set(range(1, model["cycles_total"] + 1)) - rejected


def _assert_same_model(live: dict, batch: dict) -> None:
    assert _kept(live) == _kept(batch)
    assert live["cycles_total"] == batch["cycles_total"]
    for key in ("amplitude_x_mm", "amplitude_y_mm"):
        assert live[key] == pytest.approx(batch[key], rel=1e-3)
    for key in ("amplitude_x_mm", "amplitude_y_mm"):
        assert live["ci95"][key] == pytest.approx(batch["ci95"][key], rel=1e-3)


def test_precise_stop_equals_batch_and_rejects_the_planted_cycle(tmp_path):
    capture = _steady()
    name = _name("precise")
    player = live_env.play_in_thread(capture, name, 20.0)
    result = run_live(name, "P07", tmp_path / "live", **QUIET)
    player.join(60)
    assert result["stop_reason"] == "precise" and result["exit_status"] == 0
    record = json.loads((tmp_path / "live" / "live.json").read_text("utf-8"))
    model = record["model"]
    assert record["stop_reason"] == "precise" and record["enough"]
    assert record["samples"] < capture.n_frames  # it stopped before the trial's end
    for axis in ("x", "y"):
        low, high = model["ci95"][f"amplitude_{axis}_mm"]
        mean = model[f"amplitude_{axis}_mm"]
        assert mean * 0.98 <= low and high <= mean * 1.02
    assert not model["quality"]["uncertain"]
    planted = [r for r in model["rejected"] if r["cycle"] == 3]
    assert planted and planted[0]["reason"] == ">3σ"
    assert record["latency"]["p95_s"] is not None and record["latency"]["p95_s"] < 5
    assert "subject\tsession" not in record["sheet_row"] and record["sheet_row"].startswith("P07")
    batch = _batch(tmp_path / "live", "P07", tmp_path)
    _assert_same_model(model, batch["json"])


def test_irregular_metres_clock_anywhere_equals_batch(tmp_path):
    capture = _steady(jump_cycle=None, n_cycles=14)
    name = _name("irregular")
    options = {"irregular": True, "unit": "m", "clock_start_s": 987654.321}
    player = live_env.play_in_thread(capture, name, 20.0, **options)
    result = run_live(name, "P08", tmp_path / "live", max_duration_s=60, **QUIET)
    player.join(60)
    record = json.loads((tmp_path / "live" / "live.json").read_text("utf-8"))
    assert record["rate_hz"] == 100.0 and record["stream"]["nominal_srate"] == 0
    assert result["model"] is not None
    batch = _batch(tmp_path / "live", "P08", tmp_path)
    _assert_same_model(record["model"], batch["json"])


def test_max_duration_keeps_a_readable_recording(tmp_path):
    capture = _steady(amplitude_cv=0.12)
    name = _name("maxdur")
    live_env.play_in_thread(capture, name, 10.0)  # plays on after the check stopped
    result = run_live(name, "P09", tmp_path / "live", max_duration_s=3.0, **QUIET)
    assert result["stop_reason"] == "max_duration" and result["exit_status"] != 0
    record = json.loads((tmp_path / "live" / "live.json").read_text("utf-8"))
    assert 2.9 <= record["elapsed_s"] < 6
    saved = read_capture(next((tmp_path / "live").glob("sub-*/motion/*_motion.tsv")))
    assert saved.n_frames == record["frames"] > 1000
    assert saved.labels[:4] == ("LASI", "RASI", "LPSI", "RPSI") and saved.prefix == "Sub07"


def test_lost_stream_keeps_every_sample(tmp_path):
    capture = _steady(amplitude_cv=0.12)
    name = _name("lost")
    sent = {}
    thread = threading.Thread(
        target=lambda: sent.update(play(capture, name, 20.0, stop_after_s=30.0)), daemon=True
    )
    thread.start()
    result = run_live(name, "P10", tmp_path / "live", max_duration_s=60, **QUIET)
    thread.join(30)
    assert result["stop_reason"] == "stream_lost" and result["exit_status"] != 0
    record = json.loads((tmp_path / "live" / "live.json").read_text("utf-8"))
    assert record["samples"] == sent["samples"] == 3000
    saved = read_capture(next((tmp_path / "live").glob("sub-*/motion/*_motion.tsv")))
    assert saved.n_frames == 3000


def test_an_outlet_that_comes_back_is_picked_up(tmp_path):
    capture = _steady(n_cycles=12, amplitude_cv=0.12)
    name = _name("back")
    source = f"src-{name}"
    sent = []

    def two_parts():
        sent.append(play(capture, name, 20.0, stop_after_s=20.0, source_id=source, linger_s=0.5))
        time.sleep(2.0)  # the outlet is gone for 2 s (less than the 5 s of a lost stream)
        sent.append(play(capture, name, 20.0, from_s=20.0, source_id=source, wait_s=10))

    thread = threading.Thread(target=two_parts, daemon=True)
    thread.start()
    result = run_live(name, "P11", tmp_path / "live", max_duration_s=60, **QUIET)
    thread.join(30)
    record = json.loads((tmp_path / "live" / "live.json").read_text("utf-8"))
    assert result["stop_reason"] == "stream_lost"  # lost only after the second part ended
    assert record["samples"] == sent[0]["samples"] + sent[1]["samples"] == capture.n_frames
    assert record["frames"] == capture.n_frames  # the clock went on: no gap, no overlap
    assert record["elapsed_s"] > 2.0 + sent[0]["seconds"] + sent[1]["seconds"] - 1


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run(
        [sys.executable, "-m", "waistmodel", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def _outlet(name: str, records: list[dict], rate_hz: float = 100.0):
    import pylsl

    info = pylsl.StreamInfo(name, "MoCap", len(records), rate_hz, pylsl.cf_float32, name)
    channels = info.desc().append_child("channels")
    for record in records:
        channel = channels.append_child("channel")
        for key, value in record.items():
            channel.append_child_value(key, value)
    return pylsl.StreamOutlet(info)


def _records(markers, kind="Position", unit="millimeters"):
    return [
        {"label": f"{m}_{a}", "marker": m, "type": f"{kind}{a}", "unit": unit}
        for m in markers
        for a in "XYZ"
    ]


@pytest.mark.parametrize(
    ("records", "rate_hz", "words"),
    [
        (_records(["HEAD", "C7", "LWRA", "RWRA"]), 100.0, "no waist markers found"),
        (_records(["LASI", "RASI", "LPSI", "RPSI"], kind="Orientation"), 100.0, "not a marker"),
        (_records(["LASI", "RASI", "LPSI", "RPSI"]), 5.0, "rate the model cannot use"),
        (_records(["LASI", "RASI", "LPSI", "RPSI"], unit="furlongs"), 100.0, "has unit"),
    ],
)
def test_bad_streams_are_one_line_exit_2(tmp_path, records, rate_hz, words):
    name = _name("bad")
    outlet = _outlet(name, records, rate_hz)
    done = _cli("live", "--stream", name, "--subject", "B1", "--out", str(tmp_path / "o"))
    del outlet
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and name in lines[0], done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "o" / "live.json").exists()


def test_cli_runs_demo_stream_and_live_with_exit_status(tmp_path):
    capture = _steady(n_cycles=8, amplitude_cv=0.12, extra_markers=0, prefix=None)
    from waistmodel.demo.writers import write_trial

    trial = write_trial(tmp_path / "trial.trc", capture.time_s, capture.labels, capture.points_mm)
    name = _name("cli")
    env = os.environ | {"PYTHONPATH": os.pathsep.join(sys.path)}
    player = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "waistmodel",
            "demo-stream",
            str(trial),
            "--name",
            name,
            "--speed",
            "10",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    settings = '{"min_cycles": 5, "lowpass_hz": 6}'  # a model and an ingest setting
    done = _cli(
        *["live", "--stream", name, "--subject", "C1", "--out", str(tmp_path / "o")],
        *["--settings", settings],
    )
    _out, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    assert done.returncode == 1, done.stderr  # stream_lost: the trial ended before ±2 %
    assert done.stderr.strip().splitlines()[-1].startswith("waistmodel live: the stream was lost")
    assert "sheet row" in done.stdout and "C1\t" in done.stdout
    assert json.loads((tmp_path / "o" / "live.json").read_text("utf-8"))["stop_reason"] == (
        "stream_lost"
    )


def test_layout_rules_vendor_names_metres_and_refusals():
    records = [
        {"label": f"Sub01:L_IAS {a}", "type": f"Position{a}", "unit": "meters"} for a in "XYZ"
    ]
    layout = stream_layout(records, 0.0, "stream 'v'")
    assert layout.labels == ("Sub01:L_IAS",) and layout.scale_mm.tolist() == [[1000.0] * 3]
    with pytest.raises(InputError, match="lack an X, Y or Z"):
        stream_layout(records[:2], 100.0, "stream 'v'")
    with pytest.raises(InputError, match="no channel metadata"):
        stream_layout([], 100.0, "stream 'v'")
    with pytest.raises(InputError, match="cannot use"):
        stream_layout(records, 1e20, "stream 'v'")
    with pytest.raises(InputError, match="not floating point"):
        stream_layout(records, 100.0, "stream 'v'", "string")
    # a rigid body's orientation and a confidence beside the markers are left out; type
    # "Position" with the axis in the label is a position
    mixed = [{"label": f"LASI_{a}", "type": "Position", "unit": "mm"} for a in "XYZ"]
    mixed += [{"label": "Pelvis_qw", "type": "OrientationW"}, {"label": "c", "type": "Confidence"}]
    layout = stream_layout(mixed, 120.0, "stream 'v'")
    assert layout.labels == ("LASI",) and layout.ignored_channels == (3, 4)
    with pytest.raises(InputError, match="not a marker position, and so have all 2"):
        stream_layout(mixed[3:], 120.0, "stream 'v'")


def test_recorder_places_irregular_samples_and_gaps():
    records = _records(["LASI"])
    regular = Recording(stream_layout(records, 100.0, "s"))
    stamps = 50.0 + np.arange(100) * 0.01
    stamps[60:] += 1.0  # 1 s without samples: 100 frames missing
    regular.add(np.ones((100, 3)), stamps)
    assert regular.n_frames == 200 and len(regular.gaps) == 1
    assert np.isnan(regular.capture().points_mm[60:160]).all()
    irregular = Recording(stream_layout(records, 0.0, "s"))
    times = 7.0 + np.arange(300) * 0.01 + np.random.default_rng(1).uniform(-0.003, 0.003, 300)
    irregular.add(np.arange(900, dtype=float).reshape(300, 3) + 1, times)
    assert irregular.rate_hz == 100.0 and irregular.n_frames == 300
    assert irregular.capture().points_mm[299, 0, 0] == 898.0


@needs_chromium
def test_page_in_chromium_while_the_stream_plays(tmp_path):
    capture = _steady(n_cycles=20, amplitude_cv=0.12)
    name = _name("page")
    page = tmp_path / "page" / "live.html"
    live_env.play_in_thread(capture, name, 10.0)
    results = {}
    worker = threading.Thread(
        target=lambda: results.update(
            run_live(name, "P12", tmp_path / "live", page=page, max_duration_s=12, **QUIET)
        ),
        daemon=True,
    )
    worker.start()
    deadline = time.time() + 30
    while time.time() < deadline:
        status = page.with_name("live.html.json")
        if status.exists() and json.loads(status.read_text("utf-8")).get("cycles_kept", 0) >= 3:
            break
        time.sleep(0.3)
    with chromium() as browser:
        view = browser.new_page(viewport={"width": 1000, "height": 700})
        view.goto(page.as_uri())
        first = view.locator("#counts").inner_text()
        assert "cycles kept" in first and "a'x" in first
        assert view.locator("svg polyline#path").count() == 1
        assert view.locator("#verdict").inner_text().startswith("keep going")
        view.wait_for_timeout(2500)  # the page reloads itself: the counts move on
        assert view.locator("#counts").inner_text() != first
        assert not [r for r in view.evaluate("performance.getEntriesByType('resource')")]
    worker.join(30)
    assert results["stop_reason"] == "max_duration"


def test_ctrl_c_stops_as_interrupted_and_keeps_the_samples(tmp_path):
    capture = _steady(amplitude_cv=0.12)
    name = _name("sigint")
    live_env.play_in_thread(capture, name, 10.0)
    env = os.environ | {"PYTHONPATH": os.pathsep.join(sys.path)}
    out = tmp_path / "o"
    command = [sys.executable, "-m", "waistmodel", "live", "--stream", name, "--subject", "I1"]
    process = subprocess.Popen(
        [*command, "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    time.sleep(5.0)  # started, resolved, recording (the trial plays for 10 s)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 130, err
    record = json.loads((out / "live.json").read_text("utf-8"))
    assert record["stop_reason"] == "interrupted" and record["samples"] > 1000
    assert read_capture(next(out.glob("sub-*/motion/*_motion.tsv"))).n_frames == record["frames"]


def test_the_windowed_pelvis_is_the_whole_trial_pelvis():
    capture = live_env.synthetic_capture(rate_hz=100.0, n_cycles=10)
    settings = stage_settings("ingest", None)
    waist = find_waist_roles(capture.labels)
    legs = find_leg_roles(capture.labels)
    track = PelvisTrack(waist, legs, settings)
    for n in range(50, capture.n_frames, 37):  # chunks of 0.37 s, as they arrive
        part = dataclasses.replace(
            capture, time_s=capture.time_s[:n], points_mm=capture.points_mm[:n]
        )
        try:
            track.update(part)
        except InputError:
            assert n < 300  # only while the first 2 s have not arrived
    table, meta = track.update(capture)
    whole = compute_pelvis(capture, waist, legs, None, settings)
    assert track.frame is not None  # the window was in use
    for column in ("X_mm", "Y_mm", "frame", "standing", "filled"):
        np.testing.assert_allclose(table[column], whole.columns[column], rtol=0, atol=1e-9)
    assert meta["standing_s"] == whole.meta["standing_s"]


@pytest.mark.parametrize(
    "record_of",
    [
        lambda m, a: {"label": f"{m}_{a}", "type": f"Position{a}", "unit": "millimeters"},
        lambda m, a: {"label": f"{m}_{a}", "marker": m, "type": "Position", "unit": "mm"},
        lambda m, a: {"label": f"{m}_{a}", "unit": "millimeters"},  # no type: the label says
        lambda m, a: {"label": f"{m}.{a.lower()}", "marker": m, "type": a, "unit": "mm"},
        lambda m, a: {"label": f"Sub01:{m}_{a}", "type": f"position_{a}", "unit": "mm"},
    ],
    ids=["type-PositionX", "type-Position", "no-type", "type-X", "prefixed"],
)
def test_vendor_channel_metadata_of_every_shape_gives_the_same_layout(record_of):
    """Streaming apps describe a marker's coordinate channels in several ways; every one of
    them gives the markers, their X, Y, Z channels and the unit."""
    markers = ("LASI", "RASI", "LPSI", "RPSI")
    records = [record_of(m, a) for m in markers for a in "XYZ"]
    layout = stream_layout(records, 100.0, "stream 'mocap'")
    assert [label.split(":")[-1] for label in layout.labels] == list(markers)
    assert layout.columns.tolist() == [[3 * i, 3 * i + 1, 3 * i + 2] for i in range(4)]
    assert float(layout.scale_mm.max()) == 1.0
