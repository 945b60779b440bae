"""Cohort benchmark: what a subject costs, against what its processes must at least cost.

In a fresh copy of the workflow (Snakefile, workflow/, config/) in a temporary folder, for each
cohort size: writes the synthetic demo cohort (``waistmodel demo-cohort --subjects N``), runs
``snakemake --profile workflow/profiles/local --cores CORES`` from scratch, and prints

* per stage, the mean job seconds per subject (from the ``benchmark:`` files), their sum (the cost
  of one subject's chain), and the stage's **floor**: a bare interpreter importing what that
  stage's design needs (``FLOORS``: numpy, pandas, pyarrow.parquet and the stage's scipy
  subpackages, ezc3d or matplotlib), measured in the same run (the mean of the medians of 7 starts
  just before and 7 just after the workflow); each stage's ratio to its floor (target: none above
  2.0) and the chain's ratio to the sum of the floors (target: at most 1.5);
* per stage, the split between start-up (interpreter and imports: the stage's command run once
  more with ``-X importtime`` on one subject, the sum of its top-level imports, plus a bare
  interpreter start) and work (the rest of the job's time);
* the wall time, the overhead ``1 - sum / (wall * cores)`` and, for two sizes, the scaling;
* how the cost grows with a trial's length: the work of ``waistmodel ingest`` + ``model`` on a
  1-minute and a 10-minute 200 Hz C3D trial (in one process after a warm-up, so the imports are
  not in it; median of 3 each) per frame, and their ratio (target: at most 1.3).

    .venv/bin/python benchmarks/bench_cohort.py [--subjects 20 [100]] [--cores 2] [--keep]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import io
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from waistmodel import cli
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial

REPO = Path(__file__).resolve().parents[1]
STAGES = ("ingest", "model", "plan", "cables", "report")
_TABLES = "import numpy, pandas, pyarrow.parquet"
FLOORS = {  # what each stage's design needs imported: the least its process can cost
    "ingest": f"{_TABLES}, scipy.signal, scipy.interpolate, ezc3d",
    "model": f"{_TABLES}, scipy.stats",
    "plan": f"{_TABLES}, scipy.interpolate, scipy.optimize",
    "cables": f"{_TABLES}, scipy.interpolate",
    "report": f"{_TABLES}, matplotlib; matplotlib.use('Agg'); import matplotlib.figure",
}
LONG_RATE_HZ = 200.0
LONG_MINUTES = (1, 10)


def stage_commands(root: Path, scratch: Path) -> dict[str, list[str]]:
    """Each stage's command on the cohort's first subject, writing into ``scratch``."""
    subject = "S01"
    results = root / "results" / subject
    scratch.mkdir(parents=True, exist_ok=True)
    shutil.copy2(results / "pelvis.parquet", scratch / "pelvis.parquet")
    raw = next((root / "raw" / "demo").glob(f"{subject}.*[cdv]"))
    return {
        "ingest": ["ingest", str(raw), "--out", str(scratch / "in"), "--subject", subject],
        "model": ["model", str(scratch)],
        "plan": ["plan", "--model", str(results / "model.json"), "--out", str(scratch / "plan")],
        "cables": [
            "cables",
            str(results / "plan"),
            "--robot",
            "config/robot.yaml",
            "--out",
            str(scratch / "cables.csv"),
        ],
        "report": ["report", str(results), "--out", str(scratch / "report.html")],
    }


def import_seconds(root: Path, command: list[str]) -> float:
    """The sum of the top-level imports of ``waistmodel COMMAND`` (``python -X importtime``)."""
    result = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "waistmodel", *command],
        cwd=root, env=env_for(root), capture_output=True, text=True,
    )  # fmt: skip
    if result.returncode != 0:
        tail = [line for line in result.stderr.splitlines() if not line.startswith("import time")]
        sys.exit(f"bench_cohort: waistmodel {' '.join(command)} failed: {tail[-1:]}")
    total_us = 0
    for line in result.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cumulative, name = line.split("|", 2)
            if not cumulative.strip().isdigit():
                continue  # the header line
            if name.startswith(" ") and not name.startswith("  "):  # a top-level import
                total_us += int(cumulative)
    return total_us / 1e6


def make_copy(root: Path, n_subjects: int) -> Path:
    """A copy of the workflow in ``root`` with an ``n_subjects`` demo cohort as its sheet."""
    root.mkdir(parents=True)
    shutil.copy2(REPO / "Snakefile", root / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, root / folder, ignore=ignore)
    run(root, [sys.executable, "-m", "waistmodel", "demo-cohort", "--subjects", str(n_subjects),
               "--out", "raw/demo"])  # fmt: skip
    shutil.copy2(root / "raw/demo/subjects.tsv", root / "config/subjects.tsv")
    # bytecode, as an installed package has it (pip compiles it): the jobs should not measure
    # compiling the package's sources, which PYTHONDONTWRITEBYTECODE would make every job repeat
    run(root, [sys.executable, "-m", "compileall", "-q", "workflow/src"])
    return root


def floor_seconds(root: Path, code: str, repeats: int = 7) -> float:
    """Median wall time of a bare interpreter running ``code`` (a stage's floor imports)."""
    return statistics.median(run(root, [sys.executable, "-c", code]) for _ in range(repeats))


def floors(root: Path) -> dict[str, float]:
    """{stage: its floor's median wall time}, every stage measured once in turn."""
    return {stage: floor_seconds(root, code) for stage, code in FLOORS.items()}


def long_trial_cost(scratch: Path) -> None:
    """Print the work of ingest + model on a 1- and a 10-minute 200 Hz trial per frame.

    Timed in this process with the libraries already imported (a warm-up run first), so the
    figure is the work beyond the floor itself, not a difference of two noisy process times.
    """
    base = synth.demo_specs(1)[0]  # a C3D trial with gait labels
    trials = {}
    for minutes in LONG_MINUTES:
        spec = dataclasses.replace(
            base,
            rate_hz=LONG_RATE_HZ,
            n_cycles=round((60.0 * minutes - base.standing_s) / base.period_s),
            jump_cycle=None,
            hurried_cycle=None,
        )
        trial = synth.simulate(spec)
        folder = scratch / f"long{minutes}"
        folder.mkdir(parents=True, exist_ok=True)
        raw = write_trial(
            folder / "trial.c3d", trial["time_s"], trial["labels"], trial["points_mm"]
        )
        trials[minutes] = (raw, folder, len(trial["time_s"]))

    def work_s(minutes: int) -> float:
        raw, folder, _ = trials[minutes]
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            cli.main(["ingest", str(raw), "--out", str(folder), "--subject", "L"])
            cli.main(["model", str(folder)])
        return time.perf_counter() - start

    work_s(LONG_MINUTES[0])  # warm-up: the stages' own imports and first calls
    per_frame = {}
    for minutes in LONG_MINUTES:
        seconds = statistics.median(work_s(minutes) for _ in range(3))
        frames = trials[minutes][2]
        per_frame[minutes] = seconds / frames
        print(f"  {minutes:>2}-minute trial ({frames} frames at {LONG_RATE_HZ:g} Hz): ingest + "
              f"model work {seconds:.2f} s, {per_frame[minutes] * 1e6:.1f} us/frame")  # fmt: skip
    short, long = (per_frame[m] for m in LONG_MINUTES)
    print(f"  RATIO work per frame, {LONG_MINUTES[1]} min / {LONG_MINUTES[0]} min = "
          f"{long / short:.2f} (target <= 1.3)")  # fmt: skip


def env_for(root: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root / "workflow" / "src")  # the copy's package
    return env


def run(root: Path, command: list[str], check: bool = True) -> float:
    """Run ``command`` in ``root``; return its wall time in seconds.

    On failure: stop with the end of its output if ``check``, else print a warning.
    """
    start = time.perf_counter()
    result = subprocess.run(command, cwd=root, env=env_for(root), capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if result.returncode != 0:
        failed = result.stderr.count("Error in rule ")
        if check:
            sys.exit(f"bench_cohort: {' '.join(command[:4])} ... failed:\n{result.stderr[-3000:]}")
        print(f"bench_cohort: WARNING: the run failed ({failed} failed jobs, keep-going); the "
              "figures cover the jobs that ran")  # fmt: skip
    return elapsed


def job_times(root: Path) -> dict[str, list[float]]:
    """{rule: [seconds, ...]} from ``results/benchmarks/**.tsv`` (the rule is the file's stem)."""
    times: dict[str, list[float]] = defaultdict(list)
    for path in sorted((root / "results" / "benchmarks").rglob("*.tsv")):
        with path.open(encoding="utf-8") as handle:
            for row in csv.DictReader(handle, delimiter="\t"):
                times[path.stem].append(float(row["s"]))
    return dict(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, nargs="+", default=[20])
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--keep", action="store_true", help="keep the temporary copies")
    args = parser.parse_args(argv)
    if any(n < 1 for n in args.subjects) or args.cores < 1:
        parser.error("--subjects and --cores must be positive")

    snakemake = [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local",
                 "--cores", str(args.cores)]  # fmt: skip
    work = Path(tempfile.mkdtemp(prefix="waistmodel-bench-cohort-"))
    print(f"bench_cohort: {args.cores} cores, cohorts {args.subjects}, in {work}")
    rows = []
    try:
        for n in args.subjects:
            root = make_copy(work / f"n{n}", n)
            floor_before = floors(root)
            wall_s = run(root, snakemake, check=False)
            times = job_times(root)
            floor_after = floors(root)
            floor_s = {s: (floor_before[s] + floor_after[s]) / 2 for s in STAGES}
            bare_s = statistics.median(run(root, [sys.executable, "-c", "pass"]) for _ in range(7))
            commands = stage_commands(root, work / f"n{n}-scratch")
            jobs = sum(len(v) for v in times.values())
            job_sum_s = sum(sum(v) for v in times.values())
            overhead = 1.0 - job_sum_s / (wall_s * args.cores)
            rows.append((n, wall_s, job_sum_s, overhead))
            print(f"\n{n} subjects: wall {wall_s:.1f} s ({wall_s / n:.2f} s per subject), "
                  f"{jobs} jobs, sum of job times {job_sum_s:.1f} s, overhead "
                  f"1 - sum/(wall*cores) = {overhead:.1%}")  # fmt: skip
            print(f"  {'stage':<8} {'s/subject':>10} {'start-up':>9} {'work':>7} {'floor':>7} "
                  f"{'ratio':>6}   floor: before / after the workflow")  # fmt: skip
            chain_s = 0.0
            for stage in STAGES:
                values = times.get(stage, [])
                mean_s = statistics.mean(values) if values else float("nan")
                startup_s = bare_s + import_seconds(root, commands[stage])
                chain_s += mean_s
                print(f"  {stage:<8} {mean_s:10.2f} {startup_s:9.2f} {mean_s - startup_s:7.2f} "
                      f"{floor_s[stage]:7.3f} {mean_s / floor_s[stage]:6.2f}   "
                      f"{floor_before[stage]:.3f} / {floor_after[stage]:.3f}")  # fmt: skip
            total_floor_s = sum(floor_s.values())
            worst = max(STAGES, key=lambda s: statistics.mean(times.get(s, [0])) / floor_s[s])
            print(f"  chain    {chain_s:10.2f} s per subject; floors {total_floor_s:.2f} s")
            print(f"  RATIO chain / floors = {chain_s / total_floor_s:.2f} (target <= 1.5); "
                  f"largest stage ratio {worst} "
                  f"{statistics.mean(times.get(worst, [0])) / floor_s[worst]:.2f} "
                  "(target <= 2.0)")  # fmt: skip
            for rule in sorted(set(times) - set(STAGES)):
                print(f"  (also {rule}: {len(times[rule])} job(s), {sum(times[rule]):.2f} s)")
        print("\ncost against trial length:")
        long_trial_cost(work / "long")
        if len(rows) > 1:
            (n0, wall0, sum0, _), (n1, wall1, sum1, _) = rows[0], rows[-1]
            print(f"\nscaling {n0} -> {n1} subjects (x{n1 / n0:g}): wall x{wall1 / wall0:.2f}, "
                  f"job times x{sum1 / sum0:.2f}; per-subject wall {wall0 / n0:.2f} s -> "
                  f"{wall1 / n1:.2f} s ({wall1 / n1 / (wall0 / n0):.2f} of linear)")  # fmt: skip
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
