"""The generated reference pages (docs/cli.md, docs/configuration.md) are committed, so that they
are readable in the repository; they must be what the parser and the schemas generate now
(``make docs-pages`` rewrites them)."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = ("cli.md", "configuration.md")


@pytest.fixture(scope="module")
def hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", REPO / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_committed_pages_are_what_the_code_generates(hooks, tmp_path):
    for name in PAGES:
        shutil.copy2(REPO / "docs" / name, tmp_path / name)
    changed = hooks.write_pages(tmp_path)
    assert changed == [], (
        f"{', '.join(p.name for p in changed)} out of date: run `make docs-pages` and commit"
    )


def test_the_pages_hold_the_reference_itself(hooks):
    cli = (REPO / "docs/cli.md").read_text(encoding="utf-8")
    configuration = (REPO / "docs/configuration.md").read_text(encoding="utf-8")
    for name in hooks.subcommands(_parser()):
        assert f"### `{name}` {{#{name}}}" in cli, name
    assert "| `model.r2_min` | number |" in configuration
    assert "| `max_cable_speed_mm_s` |" in configuration  # the robot file's table too
    for text in (cli, configuration):
        assert text.count("<!-- generated: ") == text.count("<!-- end generated -->")


def test_a_stale_block_is_rewritten_and_a_fresh_one_left_alone(hooks, tmp_path):
    page = tmp_path / "cli.md"
    page.write_text("# CLI\n\n<!-- generated: cli -->\nold text\n<!-- end generated -->\n")
    assert hooks.write_pages(tmp_path) == [page]
    text = page.read_text(encoding="utf-8")
    assert "old text" not in text and "### `ingest` {#ingest}" in text
    assert hooks.write_pages(tmp_path) == []


def test_docs_pages_command_writes_them(tmp_path):
    """What ``make docs-pages`` runs: ``python docs/hooks.py [DOCS_DIR]``."""
    shutil.copytree(REPO / "docs", tmp_path / "docs")
    page = tmp_path / "docs/configuration.md"
    text = page.read_text(encoding="utf-8")
    page.write_text(text.replace("| `model.r2_min` |", "| `model.r2_old` |"), encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "docs/hooks.py", str(tmp_path / "docs")], cwd=REPO, capture_output=True,
        text=True,
        timeout=120, check=True,
    )  # fmt: skip
    assert "configuration.md" in done.stdout
    assert page.read_text(encoding="utf-8") == text


def _parser():
    from waistmodel.cli import build_parser

    return build_parser()
