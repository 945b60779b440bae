# Shared by every rule file: how rules call the package, where results live, and how config and
# the cohort sheet reach them.
import json
import os
import sys

from waistmodel.cli import options_text
from waistmodel.cohort import sheet_arguments
from waistmodel.outputs import result_path as R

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
    """The stage's command-line options from the subject's sheet row (empty cells give none)."""
    return lambda w: options_text(sheet_arguments(COHORT[w.subject]).get(stage, {}))


def stage_log(stage):
    """A stage's log and the record of its latest attempt (logs survive a failed job)."""
    return {"log": R("log", stage=stage), "record": R("record", stage=stage)}
