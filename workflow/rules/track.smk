# Robot runs: each run of the runs sheet (config key runs) checked against its unit's cable schedule
# (docs: Method, "Checking a recorded run"). The sheet is read and checked when the workflow starts.
from waistmodel.track.runs import EXECUTION_FILES, load_runs, run_folder

try:
    RUNS = (
        load_runs(config["runs"], COHORT, config["raw_root"]) if config["runs"] else {}
    )
except InputError as error:
    print(f"runs sheet: {error}", file=sys.stderr)
    sys.exit(2)


def run_of(w):
    """The runs sheet row (a :class:`waistmodel.track.runs.Run`) of ``w.unit`` and ``w.run``."""
    return next(r for r in RUNS.get(w.unit, []) if r.run == w.run)


def run_file(key, unit="{unit}", run="{run}"):
    """Result ``key`` of :data:`EXECUTION_FILES` of a run."""
    return f"{R('unit_dir', unit=run_folder(unit, run))}/{EXECUTION_FILES[key]}"


def unit_executions(w):
    """The execution.json of every run of the unit (the report shows them)."""
    return [run_file("execution", w.unit, r.run) for r in RUNS.get(w.unit, [])]


rule track:
    input:
        schedule=R("cables"),
        robot=config["robot"],
        log=lambda w: run_of(w).log,
        trial=lambda w: [run_of(w).platform_trial] if run_of(w).platform_trial else [],
    output:
        execution=run_file("execution"),
        series=run_file("execution_series"),
        figure=run_file("execution_figure"),
    log:
        **stage_log("track-{run}"),
    benchmark:
        R("benchmark", stage="track-{run}")
    wildcard_constraints:
        run="[A-Za-z0-9_-]+",
    params:
        wm=WM,
        out=lambda w, output: os.path.dirname(output.execution),
        trial=lambda w, input: (
            f"--platform-trial {shlex.quote(input.trial[0])}" if input.trial else ""
        ),
        settings=stage_settings("track"),
        version=WAISTMODEL_VERSION,
    shell:
        "{params.wm} track {input.schedule:q} --robot {input.robot:q} --log {input.log:q}"
        " {params.trial} --out {params.out:q} --settings {params.settings:q}"
        " --record {log.record:q} > {log.log:q} 2>&1"
