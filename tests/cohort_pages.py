"""A few demo units run stage by stage as the workflow runs them (each stage's command with the
sheet's options and ``--record``), then ``waistmodel summary``: the pages a coordinator reads,
without Snakemake. Used by ``test_counts.py`` and ``test_report_words.py``."""

from __future__ import annotations

import shlex
from pathlib import Path

from waistmodel.cli import main, options_text
from waistmodel.cohort import load_cohort, sheet_arguments
from waistmodel.outputs import result_path

ROOT = Path(__file__).resolve().parents[1]


def run(*args: object) -> None:
    assert main([str(a) for a in args]) == 0, args


def demo_sheet(root: Path, subjects: tuple[str, ...], n_subjects: int = 8) -> Path:
    """``waistmodel demo-cohort`` into ``root/demo``; a sheet of its round-2 rows of
    ``subjects`` (sessions, trials and static trials as the demo gives them)."""
    demo = root / "demo"
    run("demo-cohort", "--out", demo, "--subjects", n_subjects)
    lines = (demo / "subjects_round2.tsv").read_text(encoding="utf-8").splitlines()
    kept = [lines[0]] + [line for line in lines[1:] if line.split("\t")[0] in subjects]
    sheet = root / "subjects.tsv"
    sheet.write_text("\n".join(kept) + "\n", encoding="utf-8")
    return sheet


def run_units(sheet: Path, results: Path) -> dict[str, str]:
    """Every stage of every unit of ``sheet`` into ``results``, then the summary; returns
    {unit id: the model stage's log line}, as the workflow's model log holds it."""
    cohort = load_cohort(sheet, "raw", check_files=False)
    lines = {}
    for unit in cohort.values():
        arguments = sheet_arguments(unit)

        def record(stage: str, folder: str = unit.id) -> list:
            return ["--record", result_path("record", results, unit=folder, stage=stage)]

        for trial in unit.trials:
            options = shlex.split(options_text(arguments["ingest"][trial.dir]))
            folder = result_path("unit_dir", results, unit=trial.dir)
            run("ingest", trial.raw, "--out", folder, "--subject", unit.subject, *options,
                *record("ingest", trial.dir))  # fmt: skip
        out = Path(result_path("unit_dir", results, unit=unit.id))
        folders = [result_path("unit_dir", results, unit=d) for d in unit.ingest_dirs]
        options = shlex.split(options_text(arguments["model"]))
        lines[unit.id] = model_line(folders, out, options, record("model"))
        run("plan", "--model", out / "model.json", "--out", out / "plan", *record("plan"))
        run("cables", out / "plan", "--robot", ROOT / "config/robot.yaml",
            "--out", out / "cables.csv", *record("cables"))  # fmt: skip
        note = shlex.split(options_text(arguments["report"]))
        run("report", out, *note, *record("report"))
    from waistmodel.report.cohort import run_summary

    run_summary(results, sheet)
    return lines


def model_line(folders: list, out: Path, options: list, record: list) -> str:
    """Run the model stage and return the first line it printed (its log line)."""
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        run("model", *folders, "--out", out, *options, *record)
    return buffer.getvalue().splitlines()[0]
