"""Motion-BIDS: the reader, ``waistmodel bids-sheet``, ``demo-cohort --bids`` and the validator."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from waistmodel.cli import main
from waistmodel.cohort import SHEET_COLUMNS, load_cohort
from waistmodel.demo import synth
from waistmodel.demo.bids import write_bids_demo
from waistmodel.ingest.readers import read_capture

REPO = Path(__file__).resolve().parents[1]
VALIDATOR = Path(sys.executable).parent / "bids-validator-deno"
WAIST = ("LASI", "RASI", "LPSI", "RPSI")
NAME = "sub-01_task-twist_tracksys-opt_motion"


def _points(n: int = 200) -> np.ndarray:
    """Four waist markers (mm) turning slowly, a pelvis 240 mm wide."""
    t = np.arange(n) / 100.0
    offsets = np.array([[110, 120, 0], [110, -120, 0], [-110, 45, 15], [-110, -45, 15]], float)
    centre = np.stack([40 * np.cos(t), 60 * np.sin(t), 1000 + 0 * t], axis=1)
    return centre[:, None, :] + offsets[None]


def _dataset(root: Path, *, units="mm", extra_channel=True, json_fields=None, missing="n/a"):
    """A one-recording dataset: sub-01 with 4 waist markers (+ an ACCEL channel)."""
    folder = root / "sub-01" / "motion"
    folder.mkdir(parents=True)
    (root / "dataset_description.json").write_text('{"Name": "t", "BIDSVersion": "1.10.0"}')
    rows = [(f"{m}_{a}", a, "POS", m, units) for m in WAIST for a in "xyz"]
    scale = {"mm": 1.0, "cm": 0.1, "m": 0.001}[units]
    values = _points().reshape(200, 12) * scale
    if extra_channel:
        rows.append(("acc_x", "x", "ACCEL", "LASI", "m/s^2"))
        values = np.column_stack([values, np.ones(200)])
    channels = pd.DataFrame(rows, columns=["name", "component", "type", "tracked_point", "units"])
    channels.to_csv(folder / "sub-01_task-twist_tracksys-opt_channels.tsv", sep="\t", index=False)
    text = pd.DataFrame(values).to_csv(sep="\t", header=False, index=False)
    (folder / f"{NAME}.tsv").write_text(text)
    fields = {"SamplingFrequency": 100, "TaskName": "twist", "MissingValues": missing}
    fields |= json_fields or {}
    (folder / f"{NAME}.json").write_text(json.dumps({k: v for k, v in fields.items() if v}))
    return folder / f"{NAME}.tsv"


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


# --- the reader --------------------------------------------------------------------------------


@pytest.mark.parametrize("units", ["mm", "cm", "m"])
def test_reader_gives_millimetres_whatever_the_channel_units(tmp_path, units):
    capture = read_capture(_dataset(tmp_path, units=units))
    assert capture.format == "bids" and capture.rate_hz == 100.0
    assert capture.labels == WAIST  # the ACCEL channel is ignored
    np.testing.assert_allclose(capture.points_mm, _points(), rtol=1e-12)
    np.testing.assert_allclose(np.diff(capture.time_s), 0.01)


def test_missing_values_n_a_and_a_number(tmp_path):
    path = _dataset(tmp_path, json_fields={"MissingValues": -9999})
    lines = path.read_text().splitlines()
    cells = lines[5].split("\t")
    cells[0:3] = ["-9999", "-9999", "-9999"]
    cells[3:6] = ["n/a", "n/a", "n/a"]
    lines[5] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    capture = read_capture(path)
    assert np.isnan(capture.points_mm[5, :2]).all() and np.isfinite(capture.points_mm[6]).all()


def test_sidecars_are_inherited_from_upper_levels(tmp_path):
    path = _dataset(tmp_path, json_fields={"SamplingFrequency": None})
    folder = path.parent
    # the rate from the dataset root, the channels from the subject level
    (tmp_path / "task-twist_tracksys-opt_motion.json").write_text('{"SamplingFrequency": 50}')
    channels = folder / "sub-01_task-twist_tracksys-opt_channels.tsv"
    channels.rename(tmp_path / "sub-01" / "sub-01_task-twist_channels.tsv")
    capture = read_capture(path)
    assert capture.rate_hz == 50.0 and capture.labels == WAIST
    # a lower level overrides a higher one
    (folder / f"{NAME}.json").write_text('{"SamplingFrequency": 200}')
    assert read_capture(path).rate_hz == 200.0


def test_the_ingest_record_hashes_the_sidecars_the_values_came_from(tmp_path):
    path = _dataset(tmp_path)
    record = tmp_path / "ingest.record.json"
    argv = ["ingest", str(path), "--out", str(tmp_path / "out"), "--record", str(record)]
    assert main([*argv, "--leg-length", "900"]) == 0
    inputs = json.loads(record.read_text())["inputs"]
    names = sorted(Path(item["path"]).name for item in inputs.values())
    assert any(n.endswith("_motion.json") for n in names), names
    assert any(n.endswith("_channels.tsv") for n in names), names


# --- bad input: one line, exit 2, nothing written -----------------------------------------------


def test_motion_tsv_without_channels_tsv(tmp_path, capsys):
    path = _dataset(tmp_path)
    next(path.parent.glob("*_channels.tsv")).unlink()
    out = tmp_path / "out"
    err = _error(capsys, ["ingest", str(path), "--out", str(out)])
    assert "no *_channels.tsv sidecar applies" in err and not out.exists()


def test_motion_tsv_without_motion_json(tmp_path, capsys):
    path = _dataset(tmp_path)
    path.with_suffix(".json").unlink()
    err = _error(capsys, ["ingest", str(path), "--out", str(tmp_path / "out")])
    assert "no *_motion.json sidecar applies" in err and not (tmp_path / "out").exists()


def test_channel_count_not_matching_the_columns(tmp_path, capsys):
    path = _dataset(tmp_path, extra_channel=False)
    channels = next(path.parent.glob("*_channels.tsv"))
    channels.write_text(channels.read_text() + "acc_x\tx\tACCEL\tLASI\tm/s^2\n")
    err = _error(capsys, ["inspect", str(path)])
    assert "row 1 has 12 columns but" in err and "lists 13 channels" in err


def test_no_pos_channels(tmp_path, capsys):
    path = _dataset(tmp_path)
    channels = next(path.parent.glob("*_channels.tsv"))
    channels.write_text(channels.read_text().replace("\tPOS\t", "\tORNT\t"))
    err = _error(capsys, ["ingest", str(path), "--out", str(tmp_path / "out")])
    assert "no POS (position) channels" in err and "ACCEL, ORNT" in err


def test_missing_sampling_frequency(tmp_path, capsys):
    path = _dataset(tmp_path, json_fields={"SamplingFrequency": None})
    err = _error(capsys, ["ingest", str(path), "--out", str(tmp_path / "out"), "--rate", "100"])
    assert "SamplingFrequency missing" in err and not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def demo_bids(tmp_path_factory) -> Path:
    """The demo cohort (1 subject + the round-2 new one) as Motion-BIDS, under raw/."""
    root = tmp_path_factory.mktemp("bids")
    write_bids_demo(root / "raw" / "bids", n_subjects=1, seed=2023)
    return root


def test_no_recording_of_the_requested_task(demo_bids, capsys, monkeypatch):
    monkeypatch.chdir(demo_bids)
    err = _error(capsys, ["bids-sheet", "raw/bids", "--out", "s.tsv", "--task", "walk"])
    assert "no recording of task 'walk'" in err and "tasks: stand, twist" in err
    assert not (demo_bids / "s.tsv").exists()


def test_two_tracking_systems_for_one_run_ask_for_tracksys(
    demo_bids, tmp_path, capsys, monkeypatch
):
    shutil.copytree(demo_bids / "raw", tmp_path / "raw")
    folder = tmp_path / "raw/bids/sub-S01/motion"
    for file in list(folder.glob("sub-S01_task-twist_tracksys-optical_*")):
        shutil.copy(file, file.with_name(file.name.replace("optical", "imu")))
    monkeypatch.chdir(tmp_path)
    argv = ["bids-sheet", "raw/bids", "--out", "s.tsv"]
    err = _error(capsys, argv)
    assert "subject S01 has 2 recordings of task 'twist'" in err
    assert "imu, optical" in err and "--tracksys" in err and not (tmp_path / "s.tsv").exists()
    assert main([*argv, "--tracksys", "optical"]) == 0
    assert "tracksys-optical" in (tmp_path / "s.tsv").read_text()
    assert "tracksys-imu" not in (tmp_path / "s.tsv").read_text()


# --- the sheet and the demo dataset ------------------------------------------------------------


def test_bids_sheet_maps_entities_static_and_leg_length(demo_bids, monkeypatch):
    monkeypatch.chdir(demo_bids)
    assert main(["bids-sheet", "raw/bids", "--out", "config/bids.tsv"]) == 0
    table = pd.read_csv("config/bids.tsv", sep="\t", dtype=str, keep_default_na=False)
    assert list(table.columns) == list(SHEET_COLUMNS)
    assert list(table["subject"]) == ["S01", "S02"]
    s02 = table.iloc[1]
    assert s02["static"].endswith("sub-S02/motion/sub-S02_task-stand_tracksys-optical_motion.tsv")
    assert not any(spec.sheet_leg_length for spec in synth.demo_specs(2))
    assert list(table["leg_length_mm"]) == ["", ""]  # n/a in participants.tsv
    assert table.iloc[0]["static"] == "" and table.iloc[0]["session"] == ""
    units = load_cohort("config/bids.tsv", "raw")  # a valid sheet: raw paths inside raw/
    assert sorted(units) == ["S01", "S02"]


def test_bids_sheet_leg_length_in_the_units_participants_json_gives(
    demo_bids, tmp_path, monkeypatch
):
    shutil.copytree(demo_bids / "raw", tmp_path / "raw")
    dataset = tmp_path / "raw/bids"
    (dataset / "participants.tsv").write_text("participant_id\tleg_length_mm\nsub-S01\t91.5\n")
    described = {"leg_length_mm": {"Description": "leg length", "Units": "cm"}}
    (dataset / "participants.json").write_text(json.dumps(described))
    monkeypatch.chdir(tmp_path)
    assert main(["bids-sheet", "raw/bids", "--out", "s.tsv"]) == 0
    table = pd.read_csv("s.tsv", sep="\t", dtype=str, keep_default_na=False)
    assert float(table.iloc[0]["leg_length_mm"]) == pytest.approx(915.0)


def test_bids_demo_holds_the_native_values_exactly(demo_bids, tmp_path):
    synth.write_demo_cohort(tmp_path, n_subjects=1)
    native = read_capture(tmp_path / "S01.c3d")
    bids = read_capture(
        demo_bids / "raw/bids/sub-S01/motion/" / "sub-S01_task-twist_tracksys-optical_motion.tsv"
    )
    assert bids.labels == native.labels and bids.rate_hz == native.rate_hz
    np.testing.assert_array_equal(bids.points_mm, native.points_mm)  # NaN where NaN
    truth = json.loads(
        (demo_bids / "raw/bids/derivatives/truth/sub-S01/S01.truth.json").read_text()
    )
    assert truth["file"] == "sub-S01_task-twist_tracksys-optical_motion.tsv"


def _validate(dataset: Path) -> list[dict]:
    if not VALIDATOR.exists():
        pytest.skip(f"bids-validator-deno is not installed in {VALIDATOR.parent}")
    try:
        done = subprocess.run(
            [str(VALIDATOR), str(dataset), "--json"], capture_output=True, text=True, timeout=300
        )
    except OSError as exc:
        pytest.skip(f"bids-validator-deno cannot run on this machine ({exc})")
    assert done.stdout.strip(), done.stderr[-2000:]
    return json.loads(done.stdout)["issues"]["issues"]


def test_the_official_validator_passes_the_demo_dataset(demo_bids, tmp_path):
    issues = _validate(demo_bids / "raw/bids")
    assert [i for i in issues if i["severity"] == "error"] == []
    # and it does check: a recording without its required SamplingFrequency is an error
    broken = tmp_path / "broken"
    shutil.copytree(demo_bids / "raw/bids", broken)
    sidecar = next((broken / "sub-S01/motion").glob("*_motion.json"))
    sidecar.write_text(json.dumps(json.loads(sidecar.read_text()) | {"SamplingFrequency": None}))
    assert any(i["severity"] == "error" for i in _validate(broken))


# --- round trip through the workflow -----------------------------------------------------------

_MODEL_KEYS = ("amplitude_x_mm", "amplitude_y_mm", "centre_x_mm", "centre_y_mm", "omega_hz")


def _workflow_copy(dest: Path) -> Path:
    shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, dest / folder, ignore=ignore)
    return dest


def _run(root: Path, sheet: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO / "workflow" / "src"))
    command = [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local"]
    done = subprocess.run(
        [*command, "--config", f"cohort={sheet}"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert done.returncode == 0, done.stderr[-3000:]


def _models(root: Path) -> dict[str, dict]:
    return {
        str(path.parent.relative_to(root / "results")): json.loads(path.read_text())
        for path in sorted((root / "results").glob("S*/**/model.json"))
    }


@pytest.mark.slow
def test_round_trip_bids_demo_gives_the_native_models(tmp_path):
    (tmp_path / "native").mkdir()
    (tmp_path / "bids").mkdir()
    native = _workflow_copy(tmp_path / "native")
    synth.write_demo_cohort(native / "raw" / "demo", n_subjects=2)
    _run(native, "raw/demo/subjects_round2.tsv")

    bids = _workflow_copy(tmp_path / "bids")
    env = {"PYTHONPATH": str(REPO / "workflow" / "src")}
    for argv in (
        ["demo-cohort", "--bids", "raw/bids", "--subjects", "2"],
        ["bids-sheet", "raw/bids", "--out", "config/bids.tsv"],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "waistmodel", *argv],
            cwd=bids,
            env=env,
            text=True,
            capture_output=True,
        )
        assert done.returncode == 0, done.stderr
    assert [i for i in _validate(bids / "raw/bids") if i["severity"] == "error"] == []
    _run(bids, "config/bids.tsv")

    expected, got = _models(native), _models(bids)
    assert sorted(got) == sorted(expected) == ["S01", "S02", "S03"]
    for unit, model in expected.items():
        for key in _MODEL_KEYS:
            assert got[unit][key] == pytest.approx(model[key], rel=1e-9, abs=1e-9), (unit, key)
        assert got[unit]["leg_length_mm"] == pytest.approx(model["leg_length_mm"], rel=1e-9)
