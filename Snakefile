# waistmodel workflow: one chain per subject, raw marker file -> report; the paper re-run; and the
# cohort summary. See README.md.

import atexit
import json
import os
import shlex
import subprocess
import sys
import time

from snakemake.utils import min_version

from waistmodel import __version__ as WAISTMODEL_VERSION
from waistmodel import settings as package_settings
from waistmodel.cables.robotfile import load_robot
from waistmodel.cohort import load_cohort
from waistmodel.errors import InputError
from waistmodel.outputs import result_path
from waistmodel.workflow_config import workflow_config

min_version("9.0")


CONFIG_FILE = "config/config.yaml"
# start-up checks, before any job, each problem one line naming the file and the key. Config files
# are data: this workflow reads them itself (safe YAML, never a yte template; not through
# `configfile:`), with Snakemake's precedence: this file, --configfile files, the files of
# --config configfiles=..., then --config values. Then the config (one validator: the schema), the
# robot file and the cohort sheet (every problem at once, with line numbers).
try:
    RUN_CONFIG_VALUES, CONFIG_SOURCES = workflow_config(
        CONFIG_FILE,
        workflow.config_settings.configfiles,
        dict(workflow.config_settings.config),
    )
    # --config 'model={r2_min: 0.99}' leaves text; model.r2_min notation; bare section keys
    package_settings.normalise_config(RUN_CONFIG_VALUES)
except InputError as error:
    print(error, file=sys.stderr)
    sys.exit(2)
config.clear()
config.update(RUN_CONFIG_VALUES)
# the files Snakemake did not read itself join its list (its records and archives name them)
workflow.configfiles.append(CONFIG_FILE)
N_CLI_CONFIGFILES = len(workflow.config_settings.configfiles)
workflow.configfiles += [path for path, _ in CONFIG_SOURCES[1 + N_CLI_CONFIGFILES : -1]]
CONFIG_PROBLEMS = package_settings.config_problems(config)
if CONFIG_PROBLEMS:
    for problem in CONFIG_PROBLEMS:
        label = package_settings.config_source(problem, CONFIG_SOURCES)
        print(f"{label}: {problem}", file=sys.stderr)
    sys.exit(2)
try:
    load_robot(config["robot"])
    COHORT = load_cohort(config["cohort"], raw_root=config["raw_root"])
except InputError as error:
    print(error, file=sys.stderr)
    sys.exit(2)
# a model unit is a subject's trials of one session (S01, or S01/pre); a trial's ingest outputs
# live in its folder: the unit's for a unit of one trial, else {unit}/trials/{trial}
UNIT_OF_FOLDER = {t.dir: u for u in COHORT.values() for t in u.trials}


wildcard_constraints:
    unit="(?!(paper|cohort|logs|benchmarks)/)[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)?",
    folder="[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)?(/trials/[A-Za-z0-9_-]+)?",


include: "workflow/rules/common.smk"
include: "workflow/rules/ingest.smk"
include: "workflow/rules/model.smk"
include: "workflow/rules/plan.smk"
include: "workflow/rules/cables.smk"
include: "workflow/rules/track.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/paper.smk"


rule all:
    default_target: True
    input:
        expand(result_path("report"), unit=list(COHORT)),
        result_path("paper"),
        "results/cohort/.run",


# The cohort summary lists failed and stale subjects too, and the run's provenance record is
# written last, so both come after the run, whatever happened. Snakemake calls neither hook when
# nothing is to be done, so rule run_marker (a job whose params change on every run) makes sure
# every run has a job: the summary and provenance then always belong to this run's sheet.
RUN_CONFIG = json.dumps(config, sort_keys=True, default=str)
# the provenance record names the run's first config file: a --configfile, else config/config.yaml
PROVENANCE_CONFIG_FILE = str(workflow.configfiles[0])


def after_run(snakemake_log, failed):
    """Write the cohort summary and the run's provenance, and leave the run's recap (a line per
    failed or stale unit with its stage, reason and log, then the summary page) to be printed
    when the process exits: after Snakemake's own last lines, so it is what a coordinator reads
    last."""
    summary = subprocess.run(
        [WM, "summary", "results", "--sheet", config["cohort"], "--run-config", RUN_CONFIG,
         "--out", "results/cohort", "--json"],
        capture_output=True, text=True,
    )  # fmt: skip
    written = summary.returncode == 0
    if not written:
        recap = [summary.stderr.strip() or "the cohort summary could not be written"]
    else:
        result = json.loads(summary.stdout)
        recap = result["recap"]
        if failed and not result["failed"]:
            logs = ", ".join(map(str, snakemake_log or []))  # Snakemake's log files
            outside = "a job outside the units failed: see its error above"
            recap.insert(0, outside + (f" (Snakemake's log: {logs})" if logs else ""))
        provenance = subprocess.run(
            [WM, "provenance", "--config", PROVENANCE_CONFIG_FILE, "--run-config", RUN_CONFIG,
             "--sheet", config["cohort"], "--command-line", shlex.join(sys.argv),
             "--out", result_path("provenance")],
            capture_output=True, text=True,
        )  # fmt: skip
        if provenance.returncode != 0:
            written = False
            recap.insert(0, provenance.stderr.strip())
    atexit.register(lambda: print("\n".join(recap), file=sys.stderr, flush=True))
    if not written:
        raise SystemExit(1)


rule run_marker:
    output:
        touch("results/cohort/.run"),
    localrule: True
    params:
        started=time.time_ns(),


onsuccess:
    after_run(log, failed=False)


onerror:
    after_run(log, failed=True)
