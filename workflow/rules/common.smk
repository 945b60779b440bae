# Shared by every rule file: how rules call the package, where results live, and how config and
# the cohort sheet reach them.
import json
import os
import shlex
import sys

from waistmodel.cli import options_text
from waistmodel.cohort import sheet_arguments
from waistmodel.ingest.stage import sidecars_of
from waistmodel.outputs import result_path as R
from waistmodel.provenance import sha256_file

# every rule calls the package's CLI from the environment running this workflow (put first on the
# PATH, which jobs inherit; the command itself stays the same on every machine, so moving the venv
# re-runs nothing); small matrix work is faster single-threaded when jobs run side by side
os.environ["PATH"] = (
    os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")
)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
WM = "waistmodel"


def stage_settings(stage):
    """A stage's config section as the JSON the CLI takes (params carry it, so a change re-runs)."""
    return json.dumps(config[stage], sort_keys=True)


def sheet_options(stage):
    """The stage's command-line options from the unit's sheet rows (empty cells give none)."""
    return lambda w: options_text(sheet_arguments(COHORT[w.unit])[stage])


def trial_of(w):
    """The sheet row (a :class:`waistmodel.cohort.Trial`) of the trial folder ``w.folder``."""
    return next(t for t in UNIT_OF_FOLDER[w.folder].trials if t.dir == w.folder)


def trial_options(w):
    """The ingest options from a trial's sheet row."""
    return options_text(sheet_arguments(UNIT_OF_FOLDER[w.folder])["ingest"][w.folder])


def trial_pelvis(w):
    """The pelvis tables of the unit's trials, in sheet order."""
    return [R("pelvis", unit=folder) for folder in COHORT[w.unit].ingest_dirs]


def stage_log(stage, folder="{unit}"):
    """A stage's log and the record of its latest attempt (logs survive a failed job)."""
    return {
        "log": R("log", unit=folder, stage=stage),
        "record": R("record", unit=folder, stage=stage),
    }


_SHA256 = {}


def raw_content(w):
    """The sha256 of the trial's raw files (the recording, its static trial, its sidecars): a
    param, so that a raw file whose content changed re-runs ingest and what depends on it even
    when its modification time did not change (Snakemake's mtime trigger cannot see that).
    """
    trial = trial_of(w)
    files = [
        trial.raw,
        *([trial.static] if trial.static else []),
        *sidecars_of(trial.raw),
    ]
    for path in map(str, files):
        if path not in _SHA256:
            _SHA256[path] = sha256_file(path) if os.path.isfile(path) else None
    return " ".join(f"{path}={_SHA256[str(path)]}" for path in map(str, files))
