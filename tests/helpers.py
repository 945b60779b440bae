"""Helpers shared by the test files: synthetic pelvis tables, the one-line-error check, a demo
trial through the pelvis and model stages, and the workflow in a copy of the repository."""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from waistmodel.cables.robotfile import load_robot
from waistmodel.cables.schedule import compute_schedule
from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.errors import InputError
from waistmodel.ingest.pelvis import compute_pelvis
from waistmodel.ingest.readers import Capture, find_leg_markers
from waistmodel.model.features import fit_model
from waistmodel.outputs import OutputSet
from waistmodel.settings import stage_settings

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
ROBOT = REPO / "config" / "robot.yaml"
RATE_HZ = 100.0
WORKFLOW_TIMEOUT_S = 600


def copy_repo(dest: Path, n_subjects: int = 2) -> Path:
    """The workflow's files (Snakefile, workflow/, config/) in ``dest`` with a demo cohort of
    ``n_subjects`` under raw/demo."""
    shutil.copy2(REPO / "Snakefile", dest / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, dest / folder, ignore=ignore)
    synth.write_demo_cohort(dest / "raw" / "demo", n_subjects=n_subjects, seed=2023)
    return dest


def package_env(root: Path | None = None) -> dict[str, str]:
    """The environment with the package of ``root`` (default: this checkout) first on the path."""
    return dict(os.environ, PYTHONPATH=str((root or REPO) / "workflow" / "src"))


def run_snakemake(
    root: Path, *args: str, timeout_s: float = WORKFLOW_TIMEOUT_S, package: Path | None = None
) -> subprocess.CompletedProcess:
    """The workflow in ``root`` with the local profile (not checked: the caller reads the exit
    status); ``package``: whose package runs it (default this checkout's)."""
    command = [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local", *args]
    return subprocess.run(
        command, cwd=root, env=package_env(package), capture_output=True, text=True,
        timeout=timeout_s,
    )  # fmt: skip


def pelvis_table(xy: np.ndarray, n_standing: int) -> pd.DataFrame:
    """A pelvis.parquet table for a horizontal path ``xy`` (n, 2) in mm (lab = subject frame,
    Z = 0), its first ``n_standing`` samples standing."""
    n = len(xy)
    return pd.DataFrame(
        {
            "frame": np.arange(n) + 1,
            "time_s": np.arange(n) / RATE_HZ,
            "x_mm": xy[:, 0],
            "y_mm": xy[:, 1],
            "z_mm": 0.0,
            "filled": False,
            "X_mm": xy[:, 0],
            "Y_mm": xy[:, 1],
            "Z_mm": 0.0,
            "standing": np.arange(n) < n_standing,
        }
    )


def simulate(n_cycles=12, jump=5, hurried=8, seed=1, noise_mm=0.3):
    """A trial in the subject frame: 2 s standing, a 0.6 s lead-in, then revolutions with
    per-cycle amplitude, period and centre variation; cycle ``jump`` has its centre moved 25 mm
    in X, cycle ``hurried`` takes half the period; the trial stops 40 % into one more revolution.
    Returns the pelvis table and the truth (means over the clean cycles)."""
    rng = np.random.default_rng(seed)
    amp_x = 70.0 * (1 + 0.05 * rng.standard_normal(n_cycles))
    amp_y = 95.0 * (1 + 0.05 * rng.standard_normal(n_cycles))
    periods = np.round(3.5 * RATE_HZ * (1 + 0.04 * rng.standard_normal(n_cycles))).astype(int)
    centres = np.array([3.0, -4.0]) + np.cumsum(1.0 * rng.standard_normal((n_cycles, 2)), axis=0)
    periods[hurried - 1] //= 2
    shifted = centres.copy()
    shifted[jump - 1, 0] += 25.0
    parts = [np.zeros((200, 2))]
    u = np.linspace(0, 1, 61)[1:]
    parts.append((shifted[0] + [amp_x[0], 0.0]) * (u * u * (3 - 2 * u))[:, None])
    lengths = [*periods, int(0.4 * periods[-1])]
    for index, samples in enumerate(lengths):
        k = min(index, n_cycles - 1)  # the tail continues the last cycle
        theta = 2 * np.pi * np.arange(samples) / periods[k]
        ellipse = np.column_stack([amp_x[k] * np.cos(theta), amp_y[k] * np.sin(theta)])
        parts.append(shifted[k] + ellipse)
    xy = np.vstack(parts) + noise_mm * rng.standard_normal((sum(map(len, parts)), 2))
    pelvis = pelvis_table(xy, n_standing=200)
    clean = np.setdiff1d(np.arange(n_cycles), [jump - 1, hurried - 1])
    truth = {
        "amplitude_x_mm": amp_x[clean].mean(),
        "amplitude_y_mm": amp_y[clean].mean(),
        "centre_x_mm": centres[clean, 0].mean(),
        "centre_y_mm": centres[clean, 1].mean(),
        "omega_hz": np.mean(RATE_HZ / periods[clean]),
        "n_cycles": n_cycles,
    }
    return pelvis, truth


def write_pelvis(folder, pelvis, leg_length_mm=950.0):
    meta = {
        "subject": "T01",
        "rate_hz": RATE_HZ,
        "n_frames": len(pelvis),
        "leg_length_mm": leg_length_mm,
        "leg_length_source": None if leg_length_mm is None else "markers",
    }
    with OutputSet(folder) as files:
        files.parquet("pelvis.parquet", pelvis, metadata=meta)
    return folder


def expect_error(path_or_none, *words):
    """pytest.raises for an InputError whose message is one line naming the file and ``words``."""

    class _Check:
        def __enter__(self):
            self._ctx = pytest.raises(InputError)
            self.info = self._ctx.__enter__()
            return self.info

        def __exit__(self, *exc):
            handled = self._ctx.__exit__(*exc)
            message = str(self.info.value)
            assert "\n" not in message
            if path_or_none is not None:
                assert str(path_or_none) in message
            for word in words:
                assert word.lower() in message.lower(), f"{word!r} not in {message!r}"
            return handled

    return _Check()


def simulated_pelvis(spec):
    """The truth and the pelvis stage's result of one simulated trial, on its arrays (no files)."""
    trial = synth.simulate(spec)
    capture = Capture(
        path=Path(f"{spec.subject}.{spec.file_format}"),
        format=spec.file_format,
        rate_hz=spec.rate_hz,
        units="mm",
        labels=tuple(trial["labels"]),
        prefix=None,
        first_frame=1,
        time_s=trial["time_s"],
        points_mm=trial["points_mm"],
    )
    legs = find_leg_markers(capture.labels)
    truth = trial["truth"]
    return truth, compute_pelvis(
        capture, truth["waist_markers"], legs, None, stage_settings("ingest")
    )


def model_of(spec):
    """The truth and the model of one simulated trial, through the pelvis stage on its arrays."""
    truth, pelvis = simulated_pelvis(spec)
    cycles, params = fit_model(pelvis.table, spec.rate_hz, stage_settings("model"))
    return truth, cycles, params


# ------------------------------------------------- the command line's bad-input promise


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (relative path -> sha256); empty when it does not exist."""
    folder = Path(folder)
    if not folder.exists():
        return {}
    return {
        str(p.relative_to(folder)): sha256(p) if p.is_file() else "dir"
        for p in sorted(folder.rglob("*"))
    }


HIDDEN_BY_DEFAULT = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


def cli(capfd, argv: list[str]) -> tuple[int, str, str, list]:
    """Run ``waistmodel ARGV`` in-process; return (status, stdout, stderr, shown warnings).

    stdout/stderr are captured at the file-descriptor level, so that anything a C library
    prints is seen too; warnings are recorded, since a real run prints each on stderr.
    """
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            status = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse's own usage errors
            status = exc.code
    out, err = capfd.readouterr()
    shown = [w for w in caught if not issubclass(w.category, HIDDEN_BY_DEFAULT)]
    return status, out, err, shown


def refused(
    capfd,
    argv: list,
    *,
    names: tuple = (),
    words: tuple = (),
    out: Path | None = None,
    inputs: tuple = (),
) -> str:
    """Assert the bad-input promise for one CLI call; return the error line.

    ``names`` must appear verbatim in the line (file, marker, row...), ``words`` in any case
    outside the paths;
    ``out`` is the output folder (or file) that must stay as it was; ``inputs`` are files whose
    bytes must not change, as must those of every file named on the command line.
    """
    out_folder = (
        None if out is None else (Path(out) if Path(out).suffix == "" else Path(out).parent)
    )
    before_out = tree(out_folder) if out_folder is not None else None
    # the inputs named, and every existing file the command line names, must stay as they were
    watched = {Path(p) for p in inputs} | {Path(a) for a in argv[1:] if Path(str(a)).is_file()}
    before_in = {str(p): sha256(p) for p in watched if p.is_file()}
    status, stdout, stderr, shown = cli(capfd, argv)
    lines = stderr.splitlines()
    assert status == 2, f"exit status {status}, stderr: {stderr!r}"
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {stderr!r}"
    assert not shown, f"warnings would print on stderr too: {[str(w.message) for w in shown]}"
    assert "Traceback" not in stderr + stdout
    line = lines[0]
    assert line.startswith(f"waistmodel {argv[0]}: error: "), line
    assert line.isprintable(), f"control characters reach the terminal: {line!r}"
    for name in names:
        assert str(name) in line, f"{name!r} not named in {line!r}"
    text = re.sub(r"\S*/\S*", "", line).lower()  # words must not match the (test-named) paths
    for word in words:
        assert word.lower() in text, f"{word!r} not in {line!r}"
    if out_folder is not None:
        assert tree(out_folder) == before_out, f"{out_folder} changed: {tree(out_folder)}"
        if out_folder.exists():
            assert not list(out_folder.rglob(".staging-*")), "a staging folder was left behind"
    for path, digest in before_in.items():
        assert sha256(Path(path)) == digest, f"{path} was modified"
    return line


# ------------------------------------------------- the robot loop


def short_schedule(path: Path, duration_s: float = 8.0, rate_hz: float = 200.0) -> Path:
    """A short schedule: the platform round a smooth loop from rest to rest."""
    robot = load_robot(ROBOT)
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    u = t / duration_s
    s = u**3 * (10 - 15 * u + 6 * u**2)  # rest to rest
    phase = 2 * math.pi * s
    position = np.column_stack([60 * np.sin(phase), 45 * (1 - np.cos(phase)), np.zeros_like(t)])
    velocity = np.gradient(position, t, axis=0)
    acceleration = np.gradient(velocity, t, axis=0)
    schedule = compute_schedule(robot, t, position, velocity, acceleration)
    pd.DataFrame(schedule.columns).to_csv(path, index=False)
    return path
