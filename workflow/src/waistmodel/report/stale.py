"""The stale mark on a unit's pages: what the summary writes at the top of ``report.html`` and
``cables.json`` while a unit's results no longer follow from its inputs, and takes off again.

The mark is added and removed as exact text (the page's bytes without it are what the report stage
wrote, so its recorded sha256 holds again once the mark is off) and the file's modification time
is kept, so that marking never makes Snakemake re-run anything.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from waistmodel.outputs import result_path
from waistmodel.report.page import esc

__all__ = ["mark_stale", "unmark_stale"]

_HTML_MARK = re.compile(r"<div class=\"stale\" data-stale>.*?</div>", re.S)
_BODY = re.compile(r"<body><main[^>]*>")
_JSON_MARK = re.compile(r'\A\{\n  "stale": "(?:[^"\\]|\\.)*",\n')


def _rewrite(path: Path, text: str) -> None:
    """Replace ``path``'s text, keeping its modification time (atomic: a temporary file)."""
    stat = path.stat()
    temporary = path.with_name(f".{path.name}.stale-mark")
    temporary.write_text(text, encoding="utf-8")
    os.utime(temporary, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    os.replace(temporary, path)


def _paths(results: str | os.PathLike, unit_id: str) -> tuple[Path, Path]:
    return (
        Path(result_path("report", results, unit=unit_id)),
        Path(result_path("cables_summary", results, unit=unit_id)),
    )


def unmark_stale(results: str | os.PathLike, unit_id: str) -> bool:
    """Take the stale mark off the unit's pages; whether there was one."""
    found = False
    marks = ((_HTML_MARK, ""), (_JSON_MARK, "{\n"))
    for path, (mark, keep) in zip(_paths(results, unit_id), marks, strict=True):
        if not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        bare = mark.sub(keep, text, count=1)
        if bare != text:
            _rewrite(path, bare)
            found = True
    return found


def mark_stale(results: str | os.PathLike, unit_id: str, reason: str) -> list[str]:
    """Put the stale mark (``reason``: the summary's) at the top of the unit's report and cable
    summary; return the files marked."""

    unmark_stale(results, unit_id)
    words = (
        f"STALE: these results no longer follow from their inputs ({reason}). Do not use this "
        "page or its cable schedule; re-run the workflow (see the cohort summary)."
    )
    report, cables = _paths(results, unit_id)
    marked = []
    if report.is_file():
        text = report.read_text(encoding="utf-8")
        banner = f'<div class="stale" data-stale>{esc(words)}</div>'
        found = _BODY.search(text)
        if found:
            _rewrite(report, text[: found.end()] + banner + text[found.end() :])
            marked.append(str(report))
    if cables.is_file():
        text = cables.read_text(encoding="utf-8")
        if text.startswith("{\n"):
            line = f'  "stale": {json.dumps(words, ensure_ascii=False)},\n'
            _rewrite(cables, "{\n" + line + text[2:])
            marked.append(str(cables))
    return marked
