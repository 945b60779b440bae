# waistmodel workflow: one chain per subject, raw marker file -> report; the paper re-run; and the
# cohort summary. See README.md.

import json
import os
import shlex
import sys
import time

import yaml
from snakemake.utils import min_version

from waistmodel import __version__ as WAISTMODEL_VERSION
from waistmodel import settings as package_settings
from waistmodel.cables.robotfile import load_robot
from waistmodel.cohort import load_cohort
from waistmodel.errors import InputError
from waistmodel.outputs import result_path

min_version("9.0")


CONFIG_FILE = "config/config.yaml"
# start-up checks, before any job, each problem one line naming the file and the key: the config
# file's YAML syntax (with its line), the config (one validator: the schema), the robot file and
# the cohort sheet (every problem at once, with line numbers)
if problem := package_settings.yaml_problem(CONFIG_FILE):
    print(problem, file=sys.stderr)
    sys.exit(2)


configfile: CONFIG_FILE


package_settings.normalise_config(config)  # --config 'model={r2_min: 0.99}' leaves text
CONFIG_PROBLEMS = package_settings.config_problems(config)
if CONFIG_PROBLEMS:
    sources = [(CONFIG_FILE, yaml.safe_load(open(CONFIG_FILE, encoding="utf-8")) or {})]
    sources += [
        (os.path.relpath(f), yaml.safe_load(open(f, encoding="utf-8")) or {})
        for f in workflow.config_settings.configfiles
    ]
    sources.append(("--config", dict(workflow.config_settings.config)))
    for problem in CONFIG_PROBLEMS:
        label = package_settings.config_source(problem, sources)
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
RUN_CONFIG = shlex.quote(json.dumps(config, sort_keys=True, default=str))
SHEET, CONFIG_FILE = shlex.quote(config["cohort"]), shlex.quote(workflow.configfiles[0])
AFTER_RUN = (
    (
        f"{WM} summary results --sheet {SHEET} --run-config {RUN_CONFIG} --out results/cohort && "
        f"{WM} provenance --config {CONFIG_FILE} --run-config {RUN_CONFIG} --sheet {SHEET} "
        f"--command-line {shlex.quote(shlex.join(sys.argv))} --out {result_path('provenance')}"
    )
    .replace("{", "{{")
    .replace("}", "}}")
)  # shell() formats its command: keep braces as text


rule run_marker:
    output:
        touch("results/cohort/.run"),
    localrule: True
    params:
        started=time.time_ns(),


onsuccess:
    shell(AFTER_RUN)


onerror:
    shell(AFTER_RUN)
