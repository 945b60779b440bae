"""Compare the results of two workflow runs file by file; exit 1 on any difference.

Usage: ``python tests/slurm/compare_outputs.py RESULTS_A RESULTS_B``

Every file under the two folders is compared except the run records that differ by nature
(``logs/`` and ``benchmarks/``: timings, host names). JSON files are compared as data after
removing every key named ``created``, ``timestamp`` or ``command_line`` at any depth; HTML pages
byte for byte once the text they mark ``data-volatile`` (the time a report was written) is taken
out; every other file (Parquet, CSV, ...) byte for byte. Both runs must hold the same set of
files, and at least one.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

from waistmodel.report.page import without_volatile

__all__ = ["SKIPPED_DIRS", "VOLATILE_KEYS", "compare_trees", "main"]

SKIPPED_DIRS = ("logs", "benchmarks")
# when the run was made and how it was started (the executor's options) differ by nature
VOLATILE_KEYS = frozenset({"created", "timestamp", "command_line"})


def _files(root: Path) -> set[str]:
    return {
        path.relative_to(root).as_posix()
        for path in root.rglob("*")
        if path.is_file() and path.relative_to(root).parts[0] not in SKIPPED_DIRS
    }


def _without_volatile(value):
    if isinstance(value, dict):
        return {k: _without_volatile(v) for k, v in value.items() if k not in VOLATILE_KEYS}
    if isinstance(value, list):
        return [_without_volatile(v) for v in value]
    return value


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def compare_trees(a: Path, b: Path) -> tuple[int, list[str]]:
    """Compare two results folders; return (number of files compared, list of differences)."""
    if not a.is_dir() or not b.is_dir():
        missing = [str(p) for p in (a, b) if not p.is_dir()]
        return 0, [f"results folder missing: {', '.join(missing)}"]
    files_a, files_b = _files(a), _files(b)
    problems = [f"only in {a}: {name}" for name in sorted(files_a - files_b)]
    problems += [f"only in {b}: {name}" for name in sorted(files_b - files_a)]
    common = sorted(files_a & files_b)
    if not common:
        problems.append(f"no output files to compare under {a} and {b}")
    for name in common:
        path_a, path_b = a / name, b / name
        if name.endswith(".json"):
            try:
                data_a = _without_volatile(json.loads(path_a.read_text(encoding="utf-8")))
                data_b = _without_volatile(json.loads(path_b.read_text(encoding="utf-8")))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                problems.append(f"{name}: not readable JSON ({exc})")
                continue
            if data_a != data_b:
                problems.append(
                    f"{name}: JSON content differs (beyond created/timestamp/command_line keys)"
                )
        elif name.endswith(".html"):
            if without_volatile(path_a.read_text("utf-8")) != without_volatile(
                path_b.read_text("utf-8")
            ):
                problems.append(f"{name}: page differs (beyond its data-volatile text)")
        elif _digest(path_a) != _digest(path_b):
            problems.append(
                f"{name}: bytes differ ({path_a.stat().st_size} vs {path_b.stat().st_size} bytes)"
            )
    return len(common), problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results_a", type=Path)
    parser.add_argument("results_b", type=Path)
    args = parser.parse_args(argv)
    compared, problems = compare_trees(args.results_a, args.results_b)
    for problem in problems:
        print(f"DIFFERENT: {problem}", file=sys.stderr)
    if problems:
        print(
            f"compare: {len(problems)} difference(s) between {args.results_a} and "
            f"{args.results_b} ({compared} files compared)",
            file=sys.stderr,
        )
        return 1
    print(f"compare: {compared} output files identical in {args.results_a} and {args.results_b}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
