"""The bad-input promise (docs/troubleshooting.md), one test per case of its tables.

For every case the CLI exits with status 2 and prints exactly one line on stderr, naming the file
(and row, column or marker where it applies), the problem and what to do; no traceback; no output
left behind (the output folder gains no file and no ``.staging-*`` folder); and the input files are
never modified (their sha256 is the same before and after every call, failing or succeeding).

Each bad file is made here, in ``tmp_path``, from small synthetic trials
(``waistmodel.demo.synth``).
The Troubleshooting page of the documentation points at these tests by name.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pytest
import yaml

from helpers import cli, refused, tree
from waistmodel.cli import main
from waistmodel.cohort import load_cohort
from waistmodel.demo.synth import demo_specs, simulate
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.settings import DEFAULTS, config_problems

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "config" / "robot.yaml"
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.json"
CONFIG = ROOT / "config" / "config.yaml"
PAPER_TABLE = ROOT / "config" / "paper" / "table1_x.csv"
WAIST = ["LASI", "RASI", "LPSI", "RPSI"]
#: body-frame offsets (mm) of the four pelvis markers, centred so that their centroid is the centre
OFFSETS = np.array([[110.0, 120.0, 0.0], [110.0, -120.0, 0.0], [-110.0, 45.0, 15.0]])
OFFSETS = np.vstack([OFFSETS, [-110.0, -45.0, 15.0]])
OFFSETS -= OFFSETS.mean(axis=0)
FAST_PLAN = '{"grid_step": 0.1}'  # a coarse (ka, kb) grid: the same checks, a fraction of the time


def twisting_spec(**changes):
    """A short, clean twisting trial: 6 cycles at 50 Hz, no planted abnormal cycle."""
    spec = demo_specs(1)[0]
    fields = {"n_cycles": 6, "rate_hz": 50.0, "jump_cycle": None, "hurried_cycle": None}
    return dataclasses.replace(spec, **(fields | changes))


def markers_about(centre: np.ndarray) -> np.ndarray:
    """The four pelvis markers (n, 4, 3) about a pelvis-centre path (n, 3), no rotation."""
    return centre[:, None, :] + OFFSETS[None, :, :]


def walking_points(rate_hz: float, kind: str, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A gait trial after 2 s of standing: overground (forward at 0.35 m/s) or on a treadmill.

    The pelvis bobs and surges twice per stride and sways once: seen from above, on a treadmill
    it draws a figure eight about a fixed place.
    """
    time_s = np.arange(int(duration_s * rate_hz)) / rate_hz
    walking = np.clip(time_s - 2.0, 0.0, None)
    on = (walking > 0).astype(float)
    step = 2 * np.pi * 1.8 * walking
    if kind == "overground":
        forward = 350.0 * walking
    else:  # treadmill: the pelvis surges back and forth about a fixed place
        forward = 12.0 * np.sin(step)
    lateral = 25.0 * np.sin(step / 2) * on
    vertical = 950.0 + 12.0 * np.sin(step) * on
    return time_s, markers_about(np.column_stack([forward, lateral, vertical]))


def write_c3d(path: Path, labels, points: np.ndarray, rate_hz: float = 50.0, units="mm") -> Path:
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    data = np.ones((4, len(labels), points.shape[0]))
    data[:3] = np.nan_to_num(points).transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d["data"]["meta_points"]["residuals"] = np.where(np.isnan(points[..., 0]), -1.0, 0.5).T[None]
    c3d.write(str(path))
    return path


@pytest.fixture(scope="module")
def trial():
    """The short twisting trial, simulated once: time_s, labels, points_mm (with gaps)."""
    return simulate(twisting_spec())


@pytest.fixture(scope="module")
def trial_files(tmp_path_factory, trial):
    """The trial written once in each format, in a read-only-by-convention raw/ folder."""
    raw = tmp_path_factory.mktemp("raw")
    return {
        fmt: write_trial(raw / f"trial.{fmt}", trial["time_s"], trial["labels"], trial["points_mm"])
        for fmt in ("csv", "trc", "c3d")
    }


@pytest.fixture(scope="module")
def ingested(tmp_path_factory, trial_files):
    """A results folder holding the trial's markers.parquet and pelvis.parquet."""
    folder = tmp_path_factory.mktemp("ingested")
    assert main(["ingest", str(trial_files["csv"]), "--out", str(folder)]) == 0
    return folder


@pytest.fixture
def subject_dir(tmp_path, ingested):
    """A private copy of the ingested folder, for a model run that must leave it unchanged."""
    folder = tmp_path / "S01"
    folder.mkdir()
    for name in ("markers.parquet", "pelvis.parquet"):
        (folder / name).write_bytes((ingested / name).read_bytes())
    return folder


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    """A plan of the paper's §3.3 case (coarse grid), for the cable stage."""
    folder = tmp_path_factory.mktemp("plan")
    argv = ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--duration", "40"]
    assert main([*argv, "--settings", FAST_PLAN, "--out", str(folder)]) == 0
    return folder


# --------------------------------------------------------------------------- files


@pytest.mark.parametrize("fmt", ["csv", "trc", "c3d"])
@pytest.mark.parametrize("command", ["inspect", "ingest"])
def test_empty_file(capfd, tmp_path, fmt, command):
    path = tmp_path / "raw" / f"empty.{fmt}"
    path.parent.mkdir()
    path.write_bytes(b"")
    out = tmp_path / "out"
    argv = [command, path] + (["--out", out] if command == "ingest" else [])
    refused(capfd, argv, names=(path,), words=("empty file",), out=out, inputs=(path,))


@pytest.mark.parametrize("fmt", ["csv", "trc"])
def test_blank_text_file(capfd, tmp_path, fmt):
    path = tmp_path / f"blank.{fmt}"
    path.write_bytes(b" \r\n\t\n\n")
    refused(capfd, ["ingest", path, "--out", tmp_path / "out"], names=(path,), words=("empty",))


@pytest.mark.parametrize("keep", [0.5, 0.98, 600 / 0x10000])
def test_truncated_c3d(capfd, tmp_path, trial_files, keep):
    blob = trial_files["c3d"].read_bytes()
    path = tmp_path / "cut.c3d"
    path.write_bytes(blob[: max(600, int(len(blob) * keep))])
    out = tmp_path / "out"
    refused(
        capfd,
        ["ingest", path, "--out", out],
        names=(path,),
        words=("truncated", "export the capture again"),
        out=out,
        inputs=(path,),
    )


@pytest.mark.parametrize(
    "damage",
    ["random bytes", "garbled parameters", "parameter length", "parameter type", "label dims"],
)
def test_corrupt_c3d(capfd, tmp_path, trial_files, damage):
    blob = bytearray(trial_files["c3d"].read_bytes())
    section = (blob[0] - 1) * 512
    if damage == "random bytes":
        blob = bytearray(b"\x02\x50" + np.random.default_rng(1).bytes(4000))
    elif damage == "garbled parameters":
        blob[section + 4 : section + 200] = b"\x7f" * 196
    elif damage == "parameter length":  # the POINT group's description claims 255 bytes
        at = blob.index(b"POINT", section) + 7
        blob[at] = 0xFF
    elif damage == "parameter type":  # POINT:USED turned into text (ezc3d crashed on this)
        at = blob.index(b"USED", section) + 6
        assert blob[at] == 2
        blob[at] = 0xFF
    else:  # POINT:LABELS without dimensions (ezc3d crashed on this)
        at = blob.index(b"LABELS", section) + 9
        assert blob[at] == 2
        blob[at] = 0
    path = tmp_path / "corrupt.c3d"
    path.write_bytes(bytes(blob))
    refused(capfd, ["inspect", path], names=(path,), words=("c3d",), inputs=(path,))


def _trc_lines(path: Path) -> list[str]:
    return path.read_bytes().decode().split("\r\n")


def test_trc_rows_with_fewer_cells(capfd, tmp_path, trial_files):
    lines = _trc_lines(trial_files["trc"])
    row = 20  # 1-based line number in the file
    cells = lines[row - 1].split("\t")
    lines[row - 1] = "\t".join(cells[:-4])
    path = tmp_path / "short.trc"
    path.write_text("\r\n".join(lines))
    line = refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, f"row {row}"),
        words=("cells", "cut short or damaged"),
        out=tmp_path / "out",
    )
    assert f"has {len(cells) - 4} cells" in line


def test_csv_rows_with_fewer_cells(capfd, tmp_path, trial_files):
    lines = trial_files["csv"].read_text().split("\n")
    row = 31
    lines[row - 1] = ",".join(lines[row - 1].split(",")[:5])
    path = tmp_path / "short.csv"
    path.write_text("\n".join(lines))
    refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, f"row {row}", "has 5 cells"),
        words=("cut short",),
        out=tmp_path / "out",
    )


@pytest.mark.parametrize("fmt", ["csv", "trc"])
def test_non_numeric_cell(capfd, tmp_path, trial_files, fmt):
    separator, newline = ("\t", "\r\n") if fmt == "trc" else (",", "\n")
    lines = trial_files[fmt].read_bytes().decode().split(newline)
    row = 40
    cells = lines[row - 1].split(separator)
    cells[4] = "12.5.3"
    lines[row - 1] = separator.join(cells)
    path = tmp_path / f"typo.{fmt}"
    path.write_bytes(newline.join(lines).encode())
    column = "column 5" if fmt == "trc" else "column 'RASI_x'"
    refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, f"row {row}", column, "'12.5.3'"),
        words=("is not a number",),
        out=tmp_path / "out",
    )


@pytest.mark.parametrize(
    ("source", "named", "words"),
    [
        ("trc", "csv", ("not a CSV file", "TRC")),
        ("csv", "trc", ("not a TRC file", "CSV")),
        ("c3d", "trc", ("not a TRC file", "C3D")),
        ("c3d", "csv", ("not a CSV file", "C3D")),
        ("trc", "c3d", ("not a C3D file", "TRC")),
        ("csv", "c3d", ("not a C3D file", "text")),
    ],
)
def test_file_not_the_format_its_extension_says(capfd, tmp_path, trial_files, source, named, words):
    path = tmp_path / f"misnamed.{named}"
    path.write_bytes(trial_files[source].read_bytes())
    refused(capfd, ["ingest", path, "--out", tmp_path / "out"], names=(path,), words=words)


@pytest.mark.parametrize("name", ["trial.txt", "trial.xlsx", "trial", "trial.c3d.bak"])
def test_unknown_extension(capfd, tmp_path, trial_files, name):
    path = tmp_path / name
    path.write_bytes(trial_files["csv"].read_bytes())
    refused(
        capfd,
        ["inspect", path],
        names=(path, ".c3d, .trc, .csv"),
        words=("unknown extension",),
        inputs=(path,),
    )


def test_missing_file(capfd, tmp_path):
    path = tmp_path / "nowhere.c3d"
    refused(capfd, ["ingest", path, "--out", tmp_path / "out"], names=(path,), words=("not found",))


# --------------------------------------------------------------------------- markers


def test_no_waist_markers(capfd, tmp_path, trial):
    labels = ["M1", "M2", "M3", "M4", *trial["labels"][4:]]
    path = write_trial(tmp_path / "unnamed.csv", trial["time_s"], labels, trial["points_mm"])
    out = tmp_path / "out"
    line = refused(
        capfd,
        ["ingest", path, "--out", out],
        names=(path, "M1, M2, M3, M4", "--markers"),
        words=("no waist markers found",),
        out=out,
        inputs=(path,),
    )
    assert all(label in line for label in labels)  # every label found is listed
    # inspect describes such a file without failing, and says why no waist markers were taken
    status, stdout, _, _ = cli(capfd, ["inspect", path, "--json"])
    assert status == 0
    report = json.loads(stdout)
    assert report["waist_markers"] is None and "--markers" in report["waist_note"]
    # and the mapping the message suggests does work
    mapping = "front_left=M1,front_right=M2,back_left=M3,back_right=M4"
    assert cli(capfd, ["ingest", path, "--out", out, "--markers", mapping])[0] == 0


def test_waist_marker_missing_beyond_fill_limit(capfd, tmp_path, trial):
    points = trial["points_mm"].copy()
    rate = 50.0
    start_s, length_s = 12.0, 4.0  # the fill limit (ingest.max_rebuild_s) is 3 s
    points[int(start_s * rate) : int((start_s + length_s) * rate), 2] = np.nan
    path = write_trial(tmp_path / "gap.trc", trial["time_s"], trial["labels"], points)
    out = tmp_path / "out"
    refused(
        capfd,
        ["ingest", path, "--out", out],
        names=(path, "'LPSI'", "t = 12.00 s", "4.00 s", "max_rebuild_s = 3 s"),
        words=("fill limit",),
        out=out,
        inputs=(path,),
    )


# --------------------------------------------------------------------------- units


def _trc_with_units(source: Path, target: Path, units: str) -> Path:
    lines = _trc_lines(source)
    values = lines[2].split("\t")
    values[4] = units
    lines[2] = "\t".join(values)
    target.write_text("\r\n".join(lines))
    return target


@pytest.mark.parametrize("fmt", ["trc", "c3d"])
def test_units_missing(capfd, tmp_path, trial_files, trial, fmt):
    if fmt == "trc":
        path = _trc_with_units(trial_files["trc"], tmp_path / "nounits.trc", "")
        where = "Units"
    else:
        path = write_c3d(tmp_path / "nounits.c3d", trial["labels"], trial["points_mm"], units="")
        where = "POINT:UNITS"
    refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, where),
        words=("units missing", "mm, cm or m"),
        out=tmp_path / "out",
    )


@pytest.mark.parametrize("fmt", ["trc", "c3d", "csv"])
def test_units_unknown(capfd, tmp_path, trial_files, trial, fmt):
    if fmt == "trc":
        path = _trc_with_units(trial_files["trc"], tmp_path / "inch.trc", "inch")
    elif fmt == "c3d":
        path = write_c3d(tmp_path / "inch.c3d", trial["labels"], trial["points_mm"], units="inch")
    else:
        path = tmp_path / "inch.csv"
        path.write_text("# units: inch\n" + trial_files["csv"].read_text())
    refused(
        capfd,
        ["inspect", path],
        names=(path, "'inch'"),
        words=("unknown length units", "use mm, cm or m"),
    )


def test_units_implausible_metres_taken_as_millimetres(capfd, tmp_path, trial):
    path = write_trial(
        tmp_path / "metres.csv", trial["time_s"], trial["labels"], trial["points_mm"] / 1000.0
    )
    line = refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, "file units 'mm'"),
        words=("waist markers span", "implausible", "metres read as millimetres", "units"),
        out=tmp_path / "out",
        inputs=(path,),
    )
    # what was measured: the largest distance between two of the four markers, ~0.28 mm here
    assert re.search(r"span 0\.2\d+ mm", line), line


def test_units_implausible_millimetres_taken_as_metres(capfd, tmp_path, trial_files):
    path = tmp_path / "saysmetres.csv"
    path.write_text("# units: m\n" + trial_files["csv"].read_text())
    refused(
        capfd,
        ["ingest", path, "--out", tmp_path / "out"],
        names=(path, "file units 'm'"),
        words=("implausible", "millimetres read as metres", "units"),
        out=tmp_path / "out",
    )


def test_units_are_judged_from_the_pelvis_not_its_motion(capfd, tmp_path):
    """A pelvis that stands still is not a units problem: ingest accepts it (the whole trial is
    standing) and the model stage says there is no twisting."""
    still = simulate(twisting_spec(static=True, standing_s=8.0))
    path = write_trial(tmp_path / "still.c3d", still["time_s"], still["labels"], still["points_mm"])
    subject = tmp_path / "S01"
    status, stdout, stderr, _ = cli(capfd, ["ingest", path, "--out", subject])
    assert status == 0, stderr
    assert re.search(r"standing 8\.0\d s", stdout), stdout
    refused(
        capfd,
        ["model", subject],
        names=(subject / "pelvis.parquet",),
        words=("no twisting",),
        out=subject,
        inputs=(path, subject / "pelvis.parquet"),
    )


# --------------------------------------------------------------------------- the static trial


@pytest.fixture(scope="module")
def moving_start(tmp_path_factory):
    """A twisting trial that starts in motion (no standing phase), as a TRC file."""
    trial = simulate(twisting_spec(standing_s=0.0, lead_in_s=0.0, n_cycles=7))
    path = tmp_path_factory.mktemp("raw") / "t2.trc"
    return write_trial(path, trial["time_s"], trial["labels"], trial["points_mm"])


def test_static_trial_missing(capfd, tmp_path, moving_start):
    static = tmp_path / "raw" / "nowhere_static.trc"
    out = tmp_path / "out"
    refused(
        capfd,
        ["ingest", moving_start, "--out", out, "--static", static],
        names=(static,),
        words=("static trial", "not found"),
        out=out,
        inputs=(moving_start,),
    )


def test_static_trial_that_moves(capfd, tmp_path, moving_start, trial_files):
    """A twisting trial given as the static trial: refused, saying how far the pelvis went."""
    out = tmp_path / "out"
    line = refused(
        capfd,
        ["ingest", moving_start, "--out", out, "--static", trial_files["csv"]],
        names=(trial_files["csv"], "standing_radius_mm = 15 mm"),
        words=("static trial", "not a static trial", "leaves the standing circle"),
        out=out,
        inputs=(moving_start, trial_files["csv"]),
    )
    assert int(re.search(r"moves up to (\d+) mm away", line).group(1)) > 50, line


def test_static_trial_without_the_waist_markers(capfd, tmp_path, moving_start):
    still = simulate(twisting_spec(static=True, standing_s=6.0))
    labels = ["M1", "M2", "M3", "M4", *still["labels"][4:]]
    static = write_trial(tmp_path / "static.csv", still["time_s"], labels, still["points_mm"])
    out = tmp_path / "out"
    refused(
        capfd,
        ["ingest", moving_start, "--out", out, "--static", static],
        names=(static, "M1, M2, M3, M4"),
        words=("static trial", "no waist markers found"),
        out=out,
        inputs=(moving_start, static),
    )


def test_trial_starting_in_motion_needs_a_static_trial(capfd, tmp_path, moving_start):
    out = tmp_path / "out"
    refused(
        capfd,
        ["ingest", moving_start, "--out", out],
        names=(moving_start, "0.5 s within 15 mm"),
        words=("no standing phase", "static trial"),
        out=out,
    )


# --------------------------------------------------------------------------- the model stage


def test_walking_trial_refused_at_ingest(capfd, tmp_path):
    """Overground walking: the pelvis travels 1.4 m; walking, not a units problem."""
    time_s, points = walking_points(50.0, "overground", 6.0)
    path = write_trial(tmp_path / "walk_overground.c3d", time_s, WAIST, points)
    out = tmp_path / "S01"
    line = refused(
        capfd,
        ["ingest", path, "--out", out, "--leg-length", "900"],
        names=(path, "more than 1000 mm"),
        words=("walking or stepping", "not twisting in place"),
        out=out,
        inputs=(path,),
    )
    assert "units" not in line and re.search(r"travels 1[34]\d\d mm", line), line


@pytest.mark.parametrize(("kind", "duration_s"), [("treadmill", 12.0)])
def test_no_twisting_walking_trial(capfd, tmp_path, kind, duration_s):
    """A treadmill's figure eight stays in place: ingest accepts it, the model finds no twist."""
    time_s, points = walking_points(50.0, kind, duration_s)
    path = write_trial(tmp_path / f"walk_{kind}.c3d", time_s, WAIST, points)
    subject = tmp_path / "S01"
    assert cli(capfd, ["ingest", path, "--out", subject, "--leg-length", "900"])[0] == 0
    refused(
        capfd,
        ["model", subject],
        names=(subject / "pelvis.parquet",),
        words=("no twisting",),
        out=subject,
        inputs=(path, subject / "pelvis.parquet"),
    )


def test_fewer_than_min_cycles(capfd, tmp_path):
    short = simulate(twisting_spec(n_cycles=3))
    path = write_trial(tmp_path / "short.csv", short["time_s"], short["labels"], short["points_mm"])
    subject = tmp_path / "S01"
    assert cli(capfd, ["ingest", path, "--out", subject])[0] == 0
    refused(
        capfd,
        ["model", subject],
        names=(subject / "pelvis.parquet", "min_cycles = 5"),
        words=("found 3 complete twisting cycle(s)", "record more revolutions"),
        out=subject,
    )


def test_every_cycle_rejected(capfd, subject_dir):
    refused(
        capfd,
        ["model", subject_dir, "--settings", '{"r2_min": 0.99999}'],
        names=(subject_dir / "pelvis.parquet",),
        words=("every cycle was rejected", "excessive fitting residual"),
        out=subject_dir,
    )


def test_every_cycle_rejected_judge_table(capfd, tmp_path):
    table = tmp_path / "table1_x.csv"
    table.write_bytes(PAPER_TABLE.read_bytes())
    refused(
        capfd,
        ["judge", table, "--settings", '{"r2_min": 0.99999}'],
        names=(table,),
        words=("every cycle was rejected", "15 excessive fitting residual"),
        inputs=(table,),
    )


# --------------------------------------------------------------------------- plan and cables


@pytest.mark.parametrize(
    ("options", "binding"),
    [
        (["--h-range", "1000", "1001"], "h_hi_mm (--h-range)"),
        (["--h-range", "1101", "1300"], "h_lo_mm (--h-range)"),
        (["--alpha-max", "0.001"], "alpha_max_rad (--alpha-max)"),
    ],
)
def test_no_ka_kb_satisfies_the_constraints(capfd, tmp_path, options, binding):
    out = tmp_path / "plan"
    argv = ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", *options]
    refused(
        capfd,
        [*argv, "--settings", FAST_PLAN, "--out", out],
        names=(binding,),
        words=("no (ka, kb) satisfies the constraints", "relax"),
        out=out,
    )
    assert not out.exists()


@pytest.mark.parametrize(
    ("line", "replacement", "words"),
    [
        ("max_cable_speed_mm_s: 300.0", "max_cable_speed_mm_s: 0.5", ("speed", "exceeds 0.5")),
        ("max_cable_accel_mm_s2: 2000.0", "max_cable_accel_mm_s2: 0.01", ("acceleration",)),
        ("cable_length_mm: [600.0, 1100.0]", "cable_length_mm: [800.0, 850.0]", ("length",)),
        ("tension_N: [20.0, 600.0]", "tension_N: [20.0, 110.0]", ("tension", "20–110 N")),
    ],
)
def test_cable_pose_outside_limits(capfd, tmp_path, plan_dir, line, replacement, words):
    text = ROBOT.read_text()
    assert line in text
    robot = tmp_path / "robot.yaml"
    robot.write_text(text.replace(line, replacement))
    out = tmp_path / "S01" / "cables.csv"
    out.parent.mkdir()
    refused(
        capfd,
        [
            "cables",
            plan_dir,
            "--robot",
            robot,
            "--out",
            out,
            "--settings",
            '{"control_rate_hz": 10}',
        ],
        names=(plan_dir / "plan.json", "t = ", "cable "),
        words=words,
        out=out,
        inputs=(robot, plan_dir / "plan.json"),
    )


def test_cable_tensions_infeasible_at_home(capfd, tmp_path, plan_dir):
    robot = tmp_path / "robot.yaml"
    robot.write_text(
        ROBOT.read_text().replace("tension_N: [20.0, 600.0]", "tension_N: [20.0, 60.0]")
    )
    out = tmp_path / "cables.csv"
    refused(
        capfd,
        ["cables", plan_dir, "--robot", robot, "--out", out],
        names=(robot, "tension_N [20, 60] N"),
        words=("home pose", "widen tension_N"),
        out=out,
    )


# --------------------------------------------------------------------------- the cohort sheet


def _sheet(tmp_path: Path, rows: list[str]) -> Path:
    sheet = tmp_path / "subjects.tsv"
    header = "subject\traw\tmarkers\trate_hz\tleg_length_mm\tnotes"
    sheet.write_text("\n".join([header, *rows]) + "\n")
    return sheet


@pytest.fixture
def raw_root(tmp_path) -> Path:
    root = tmp_path / "raw"
    root.mkdir()
    for name in ("S01.c3d", "S02.trc", "S03.csv"):
        (root / name).write_text("placeholder")
    return root


def _cohort_problem(sheet: Path, raw_root: Path) -> str:
    with pytest.raises(InputError) as caught:
        load_cohort(sheet, raw_root=raw_root)
    message = str(caught.value)
    assert "\n" not in message and str(sheet) in message
    return message


def test_cohort_duplicate_ids(tmp_path, raw_root):
    """Rows of one subject are its trials; the same (subject, session, trial) twice is refused."""
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text(
        f"subject\tsession\ttrial\traw\nS01\tpre\tt1\t{raw_root}/S01.c3d\n"
        f"S01\tpre\tt1\t{raw_root}/S02.trc\nS01\tpost\tt1\t{raw_root}/S03.csv\n"
    )
    assert "line 3: duplicate trial 't1' of subject 'S01', session 'pre' (first on line 2)" in (
        _cohort_problem(sheet, raw_root)
    )


@pytest.mark.parametrize("subject", ["S 01", "S01;rm", "S/01", "../S01", "<b>S01</b>", "Ü01", ""])
def test_cohort_bad_characters_in_ids(tmp_path, raw_root, subject):
    sheet = _sheet(tmp_path, [f"{subject}\t{raw_root}/S01.c3d\t\t\t\t"])
    message = _cohort_problem(sheet, raw_root)
    if subject:
        assert (
            f"line 2: subject: {subject!r} is not allowed; use letters, digits, _ and - only"
            in (message)
        )
    else:
        assert "line 2: subject: missing; it is required" in message


@pytest.mark.parametrize(
    ("raw", "problem"),
    [
        ("{root}/../S01.c3d", "is outside"),
        ("/etc/passwd", "is outside"),
        ("{root}/sub/../../elsewhere.trc", "is outside"),
        ("{root}/S09.c3d", "does not exist"),
        ("", "empty raw path"),
    ],
)
def test_cohort_raw_paths_outside_raw_or_missing(tmp_path, raw_root, raw, problem):
    sheet = _sheet(tmp_path, [f"S01\t{raw.format(root=raw_root)}\t\t\t\t"])
    message = _cohort_problem(sheet, raw_root)
    assert "line 2:" in message and problem in message


@pytest.mark.parametrize(
    ("rate_hz", "leg_length_mm", "problem"),
    [
        ("fast", "", "rate_hz: 'fast' is not allowed; use a number > 0"),
        ("", "-3", "leg_length_mm: -3.0 is not allowed; use a number > 0"),
        ("", "nan", "leg_length_mm: nan is not a finite number; use a number > 0"),
        ("0", "", "rate_hz: 0.0 is not allowed; use a number > 0"),
        ("", "912,5", "leg_length_mm: '912,5' is not allowed; use a number > 0"),
        ("inf", "", "rate_hz: inf is not a finite number; use a number > 0"),
    ],
)
def test_cohort_wrong_column_types(tmp_path, raw_root, rate_hz, leg_length_mm, problem):
    sheet = _sheet(tmp_path, [f"S01\t{raw_root}/S01.c3d\t\t{rate_hz}\t{leg_length_mm}\t"])
    assert f"line 2: {problem}" in _cohort_problem(sheet, raw_root)


def test_cohort_all_problems_in_one_message(tmp_path, raw_root):
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text(
        "# the cohort\n"
        "subject\traw\tmarkers\trate_hz\tleg_length_mm\tnotes\n"
        f"S01\t{raw_root}/S01.c3d\t\t\t880\t\n"
        "# a comment line between rows\n"
        f"S01\t{raw_root}/S02.trc\t\t\t900\t\n"
        f"bad id\t{raw_root}/S03.csv\t\t\t\t\n"
        f"S04\t{raw_root}/../S04.c3d\t\t\t\t\n"
        f"S05\t{raw_root}/S05.c3d\t\tfast\t-1\t\n"
    )
    message = _cohort_problem(sheet, raw_root)
    assert message.startswith(f"{sheet}: 6 problem(s): ")
    for expected in (
        "line 3: the trials of S01 give different leg lengths (880, 900 mm)",
        "line 6: subject: 'bad id' is not allowed",
        "line 7: raw path",
        "line 8: raw file",
        "line 8: rate_hz: 'fast' is not allowed; use a number > 0",
        "line 8: leg_length_mm: -1.0 is not allowed; use a number > 0",
    ):
        assert expected in message, expected


def test_cohort_sheet_problems_via_cli(capfd, tmp_path, raw_root):
    sheet = _sheet(
        tmp_path,
        [f"S01\t{raw_root}/S01.c3d\t\t\t880\t", f"S01\t{raw_root}/S02.trc\t\t\t900\t"],
    )
    out = tmp_path / "cohort"
    refused(
        capfd,
        ["summary", tmp_path / "results", "--sheet", sheet, "--out", out],
        names=(sheet, "line 2"),
        words=("different leg lengths",),
        out=out,
        inputs=(sheet,),
    )


# --------------------------------------------------------------------------- configuration


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("plan", "duration_s", -5.0),
        ("plan", "duration_s", 0),
        ("model", "r2_min", 1.5),
        ("model", "r2_min", -0.1),
        ("ingest", "max_gap_s", -0.1),
        ("ingest", "max_rebuild_s", 0),
        ("ingest", "min_standing_s", -1.0),
        ("ingest", "filter_order_total", 3),
        ("ingest", "lowpass_hz", -6.0),
        ("model", "min_cycles", 0),
        ("model", "min_cycles", 2.5),
        ("model", "drift_sigma", "three"),
        ("model", "point_count_tolerance", 2.0),
        ("plan", "kt", 4.0),
        ("plan", "alpha_max_rad", 2.0),
        ("plan", "grid_step", 0.0),
        ("plan", "quintic_mode", "fast"),
        ("plan", "kb", 2.0),  # the node parameters are searched, not set: no such setting
        ("cables", "control_rate_hz", -1.0),
        ("model", "r2_min", float("nan")),  # a JSON schema's ranges let NaN through
        ("plan", "duration_s", float("inf")),
        ("ingest", "max_gap_s", float("-inf")),
    ],
)
def test_config_values_out_of_range_are_refused(section, key, value):
    """The workflow's start-up check (the one validator of config and settings) refuses each,
    naming the key."""
    config = yaml.safe_load(CONFIG.read_text())
    config[section][key] = value
    problems = config_problems(config)
    assert problems, f"the config check accepts {section}.{key} = {value!r}"
    assert any(problem.startswith(f"{section}.{key}") for problem in problems), problems


def test_kb_is_not_a_setting_so_it_cannot_leave_its_range(capfd):
    """kb (and ka) are searched over 0.5 <= kb <= 1.5 by the plan stage, never configured."""
    assert not any("kb" in key or "ka" in key for key in DEFAULTS["plan"])
    refused(
        capfd,
        ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--settings", '{"kb": 2}'],
        names=("kb",),
        words=("unknown plan setting",),
    )


@pytest.mark.parametrize(
    ("stage", "settings", "named"),
    [
        ("model", {"r2_min": 1.5}, "r2_min"),
        ("model", {"r2_min": -0.1}, "r2_min"),
        ("model", {"min_cycles": 0}, "min_cycles"),
        ("model", {"point_count_tolerance": 0}, "point_count_tolerance"),
        ("model", {"drift_sigma": "x"}, "drift_sigma"),
        ("plan", {"duration_s": -5}, "duration_s"),
        ("plan", {"kt": 5}, "kt"),
        ("plan", {"grid_step": 0}, "grid_step"),
        ("plan", {"alpha_max_rad": 2.0}, "alpha_max"),
        ("cables", {"control_rate_hz": -1}, "control_rate_hz"),
        ("ingest", {"lowpass_hz": -1}, "lowpass_hz"),
        ("ingest", {"max_rebuild_s": -1}, "max_rebuild_s"),
        ("ingest", {"max_gap_s": -1}, "max_gap_s"),
        ("ingest", {"filter_order_total": 3}, "filter_order_total"),
        ("ingest", {"min_standing_s": -1}, "min_standing_s"),
        ("ingest", {"max_gap_s": "abc"}, "max_gap_s"),
        ("ingest", {"max_gap_s": float("nan")}, "max_gap_s"),
        ("model", {"r2_min": float("nan")}, "r2_min"),
        ("plan", {"duration_s": float("inf")}, "duration_s"),
        ("ingest", {"no_such_setting": 1}, "no_such_setting"),
    ],
)
def test_config_values_out_of_range_cli(
    capfd, tmp_path, trial_files, subject_dir, plan_dir, stage, settings, named
):
    if stage == "ingest":
        out = tmp_path / "out"
        argv = ["ingest", trial_files["csv"], "--out", out]
    elif stage == "model":
        out = subject_dir
        argv = ["model", subject_dir]
    elif stage == "plan":
        out = tmp_path / "plan"
        argv = ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--out", out]
    else:
        out = tmp_path / "cables.csv"
        argv = ["cables", plan_dir, "--robot", ROBOT, "--out", out]
    refused(capfd, [*argv, "--settings", json.dumps(settings)], names=(named,), out=out)


def test_config_values_out_of_range_config_file(capfd, tmp_path, subject_dir):
    config = yaml.safe_load(CONFIG.read_text())
    config["model"]["r2_min"] = 2.0
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config))
    refused(
        capfd, ["model", subject_dir, "--config", path], names=("r2_min", "2.0"), out=subject_dir
    )


def test_config_nan_is_refused_by_the_start_up_check():
    config = yaml.safe_load(CONFIG.read_text())
    config["model"]["r2_min"] = float("nan")
    assert config_problems(config) == [
        "model.r2_min: nan is not a finite number; use a number >= 0 and <= 1"
    ]


@pytest.mark.parametrize(
    ("text", "words"), [("{r2_min: 1}", "not a JSON object"), ("[1]", "JSON object")]
)
def test_settings_option_not_a_json_object(capfd, subject_dir, text, words):
    refused(capfd, ["model", subject_dir, "--settings", text], words=(words,), out=subject_dir)


def test_negative_durations_on_the_command_line(capfd, tmp_path):
    out = tmp_path / "plan"
    refused(
        capfd,
        ["plan", "--ax", "78", "--ay", "102.5", "--leg-length", "1100", "--duration", "-40"],
        names=("duration_s", "-40"),
        out=out,
    )


# --------------------------------------------------------------------------- raw/ is read only


def test_raw_never_modified(capfd, tmp_path, trial):
    raw = tmp_path / "raw"
    raw.mkdir()
    files = [
        write_trial(raw / f"S01.{fmt}", trial["time_s"], trial["labels"], trial["points_mm"])
        for fmt in ("csv", "trc", "c3d")
    ]
    (raw / "cut.c3d").write_bytes(files[2].read_bytes()[:3000])
    (raw / "empty.trc").write_bytes(b"")
    before = tree(raw)
    stamps = {p: p.stat().st_mtime_ns for p in raw.iterdir()}
    results = tmp_path / "results"
    calls = [
        (["inspect", files[0], "--json"], 0),
        (["inspect", files[2]], 0),
        (["ingest", files[1], "--out", results / "S01"], 0),
        (["model", results / "S01"], 0),
        (["ingest", files[2], "--out", results / "S02"], 0),
        (["ingest", raw / "cut.c3d", "--out", results / "S03"], 2),
        (["ingest", raw / "empty.trc", "--out", results / "S04"], 2),
        (["ingest", files[0], "--out", results / "S05", "--markers", "front=NOPE"], 2),
        (["ingest", files[0], "--out", results / "S06", "--settings", '{"max_rebuild_s": 0.1}'], 2),
    ]
    for argv, expected in calls:
        status, _, stderr, _ = cli(capfd, argv)
        assert status == expected, (argv, stderr)
        assert tree(raw) == before, f"raw/ changed after {argv}"
    assert {p: p.stat().st_mtime_ns for p in raw.iterdir()} == stamps
    assert not list(raw.rglob(".staging-*"))


# --------------------------------------------------------------------------- untrusted text

HOSTILE = '<script>alert("x")</script>'


def test_untrusted_label_passes_through_inspect_json(capfd, tmp_path, trial):
    labels = [*trial["labels"], HOSTILE, "tab\there", "Ω-ünïcode"]
    points = np.concatenate([trial["points_mm"], trial["points_mm"][:, :3]], axis=1)
    for fmt in ("c3d", "csv"):
        path = write_trial(tmp_path / f"hostile.{fmt}", trial["time_s"], labels, points)
        status, stdout, stderr, _ = cli(capfd, ["inspect", path, "--json"])
        assert status == 0, stderr
        report = json.loads(stdout)
        assert HOSTILE in report["labels"], report["labels"]
        assert "Ω-ünïcode" in report["labels"]


@pytest.mark.parametrize("hostile", [HOSTILE, "line\nbreak", "carriage\rreturn", "\x1b[31mred"])
def test_untrusted_label_never_breaks_a_one_line_error(capfd, tmp_path, trial, hostile):
    labels = [hostile, "M2", "M3", "M4", *trial["labels"][4:]]
    path = write_c3d(tmp_path / "hostile.c3d", labels, trial["points_mm"])
    out = tmp_path / "out"
    line = refused(
        capfd,
        ["ingest", path, "--out", out],
        names=(path,),
        words=("no waist markers found",),
        out=out,
    )
    if hostile == HOSTILE:
        assert HOSTILE in line
    # a mapping naming the hostile label that is not in the file: still one line
    refused(capfd, ["ingest", path, "--out", out, "--markers", f"front={hostile}x"], out=out)


# --------------------------------------------------------------------------- a real process


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda p: p.write_bytes(b""), "empty file"),
        (lambda p: p.write_bytes(b"\x02\x50" + bytes(range(256)) * 4), "c3d"),
    ],
)
def test_real_process_one_line_exit_2(tmp_path, make, words):
    """``python -m waistmodel`` as users run it: exit 2 and one line on the real stderr."""
    path = tmp_path / "bad.c3d"
    make(path)
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "WAISTMODEL_DEBUG"}
    result = subprocess.run(
        [sys.executable, "-m", "waistmodel", "ingest", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and "Traceback" not in result.stderr
    assert str(path) in result.stderr and words in result.stderr.lower()
    assert result.stdout == "" and not out.exists()
