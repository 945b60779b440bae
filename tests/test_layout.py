"""The house stays easy to find one's way in: one subpackage per stage, small modules, a report
that only reads, one definition of where results live, and an import graph read from the sources
(every ``import`` and ``from … import``, those inside functions and ``TYPE_CHECKING`` blocks too)
with no circle, no upward import and no module using the private names of another."""

import ast
import re
from pathlib import Path

import pytest

from waistmodel.outputs import RESULTS, STAGE_OUTPUTS, STAGES, result_path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workflow" / "src" / "waistmodel"
MODULES = sorted(PACKAGE.rglob("*.py"))


LAYERS = (
    ("waistmodel", "waistmodel.__main__", "waistmodel.errors", "waistmodel.settings"),
    (
        "waistmodel.outputs",
        "waistmodel.labels",
        "waistmodel.labelnames",
        "waistmodel.waistpath",
        "waistmodel.figures",
    ),
    ("waistmodel.cohort", "waistmodel.provenance", "waistmodel.workflow_config"),
    ("waistmodel.ingest", "waistmodel.bids_sheet"),
    ("waistmodel.model",),
    ("waistmodel.plan",),
    ("waistmodel.cables",),
    ("waistmodel.track",),
    ("waistmodel.report",),
    ("waistmodel.paper", "waistmodel.demo", "waistmodel.live"),
    ("waistmodel.commands", "waistmodel.cli"),
)
"""The layers, lowest first: the shared base, the shared records, then the stages in the order
data flows, the pages, the paper re-run and the demo, the command line. A module imports only
from its own layer or below (``__main__`` runs the CLI: the one way up)."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


NAMES = {_module_name(path): path for path in MODULES}


def _imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) for every import of a waistmodel module in ``path``; ``name`` is the
    imported name of a ``from`` import that is not itself a module."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("waistmodel"):
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.append((full, None) if full in NAMES else (node.module, alias.name))
        elif isinstance(node, ast.Import):
            found += [(a.name, None) for a in node.names if a.name.startswith("waistmodel")]
    return found


GRAPH = {
    name: {target for target, _ in _imports(path) if target in NAMES and target != name}
    for name, path in NAMES.items()
}


def _in(name: str, member: str) -> bool:
    """A module is the member, or inside it when the member is a subpackage (not the root)."""
    subpackage = member != "waistmodel" and member in NAMES and NAMES[member].name == "__init__.py"
    return name == member or (subpackage and name.startswith(member + "."))


def _layer(name: str) -> int:
    return next(rank for rank, members in enumerate(LAYERS) if any(_in(name, m) for m in members))


def test_every_module_has_a_layer():
    assert all(isinstance(_layer(name), int) for name in NAMES)


def test_the_import_graph_has_no_circle():
    state: dict[str, int] = {}  # 1 on the path being walked, 2 done

    def walk(name: str, path: list[str]) -> None:
        state[name] = 1
        for target in sorted(GRAPH[name]):
            assert state.get(target) != 1, " -> ".join([*path, name, target])
            if target not in state:
                walk(target, [*path, name])
        state[name] = 2

    for name in sorted(GRAPH):
        if name not in state:
            walk(name, [])


def test_no_module_imports_from_a_layer_above_its_own():
    upward = [
        f"{name} -> {target}"
        for name, targets in GRAPH.items()
        if name != "waistmodel.__main__"
        for target in targets
        if _layer(target) > _layer(name)
    ]
    assert not upward, upward


def test_no_private_name_is_imported_from_another_module():
    private = [
        f"{name} imports {alias} from {module}"
        for name, path in NAMES.items()
        for module, alias in _imports(path)
        if alias and alias.startswith("_") and not alias.startswith("__") and module != name
    ]
    assert not private, private


def test_the_checks_see_what_they_check():
    """The graph holds a known import, a lazy one and a layer order that would be violated."""
    assert "waistmodel.waistpath" in GRAPH["waistmodel.model.features"]
    assert "waistmodel.plan.stage" in GRAPH["waistmodel.commands"]  # imported inside a function
    assert _layer("waistmodel.plan.bspline") > _layer("waistmodel.model.features")


@pytest.mark.parametrize("stage", ["ingest", "model", "plan", "cables", "track", "report"])
def test_one_subpackage_per_stage_with_its_rule_file(stage):
    assert (PACKAGE / stage / "__init__.py").is_file()
    rule_file = {"report": "report.smk"}.get(stage, f"{stage}.smk")
    assert (ROOT / "workflow" / "rules" / rule_file).is_file()


@pytest.mark.parametrize("module", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_over_500_lines(module):
    assert len(module.read_text(encoding="utf-8").splitlines()) <= 500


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


def test_no_test_file_imports_another():
    """Helpers shared by test files live in helpers modules (tests/helpers.py, c3dfiles.py, …),
    never in a test file another one imports."""
    tests = Path(__file__).resolve().parent
    offenders = []
    for path in sorted(tests.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = (
                [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else []
            )
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0].startswith("test_")]
    assert not offenders, offenders
