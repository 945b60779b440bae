"""The house stays easy to find one's way in: one subpackage per stage, small modules, a report
that only reads, one definition of where results live."""

import ast
import re
from pathlib import Path

import pytest

from waistmodel.outputs import RESULTS, STAGE_OUTPUTS, STAGES, result_path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workflow" / "src" / "waistmodel"
MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("stage", ["ingest", "model", "plan", "cables", "report"])
def test_one_subpackage_per_stage_with_its_rule_file(stage):
    assert (PACKAGE / stage / "__init__.py").is_file()
    rule_file = {"report": "report.smk"}.get(stage, f"{stage}.smk")
    assert (ROOT / "workflow" / "rules" / rule_file).is_file()


@pytest.mark.parametrize("module", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_over_550_lines(module):
    assert len(module.read_text(encoding="utf-8").splitlines()) <= 550


PLANNING = {"quintic_plan", "cycloid_plan", "ReferencePath", "quintic_bspline", "grid_factors"}


@pytest.mark.parametrize("module", sorted((PACKAGE / "report").glob("*.py")), ids=lambda p: p.name)
def test_the_report_reads_plans_and_never_recomputes_them(module):
    tree = ast.parse(module.read_text(encoding="utf-8"))
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert not names & PLANNING
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported & {"waistmodel.plan.p2p", "waistmodel.waistpath"} == set()


def test_algorithm_modules_know_no_paths_or_provenance():
    """Only stage modules (and the shared output/record helpers) write results or provenance."""
    writers = set()
    for module in MODULES:
        text = module.read_text(encoding="utf-8")
        if re.search(r"\bOutputSet\(|\bprovenance\(", text):
            writers.add(module.relative_to(PACKAGE).as_posix())
    allowed = {
        "outputs.py",
        "provenance.py",
        "demo/synth.py",
        "demo/bids.py",
        "paper/rerun.py",
        "cli.py",
        "commands.py",
        "ingest/stage.py",
        "model/stage.py",
        "plan/stage.py",
        "cables/stage.py",
        "track/stage.py",
        "report/subject.py",
        "report/cohort.py",
    }
    assert writers <= allowed, sorted(writers - allowed)


def test_the_results_layout_is_defined_once_and_used_by_the_rules():
    assert set(STAGE_OUTPUTS) == set(STAGES)
    assert all(key in RESULTS for keys in STAGE_OUTPUTS.values() for key in keys)
    assert result_path("model", unit="S01") == "results/S01/model.json"
    for rules in (ROOT / "workflow" / "rules").glob("*.smk"):
        if rules.name == "paper.smk":
            continue
        assert '"results/' not in rules.read_text(encoding="utf-8"), rules.name
