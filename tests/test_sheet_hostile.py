"""Hostile and unusual cohort sheets: each ends in one line naming the sheet, the row and the
column, never in a traceback or in Snakemake's own errors; a sheet saved as CSV is read too."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from waistmodel.cohort import load_cohort
from waistmodel.errors import InputError

REPO = Path(__file__).resolve().parents[1]
HEADER = "subject\traw\trate_hz\tleg_length_mm\tnotes"


@pytest.fixture
def raw_root(tmp_path) -> Path:
    root = tmp_path / "raw"
    root.mkdir()
    for name in ("S01.c3d", "S02.trc"):
        (root / name).write_text("placeholder")
    return root


def _problem(sheet: Path, raw_root: Path) -> str:
    with pytest.raises(InputError) as caught:
        load_cohort(sheet, raw_root=raw_root)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{sheet}: ")
    return message


def _tsv(tmp_path: Path, *rows: str, header: str = HEADER) -> Path:
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return sheet


@pytest.mark.parametrize(
    ("subject", "why"),
    [
        ("S" * 65, "at most 64 characters"),
        ("--help", "starting with a letter or digit"),
        ("_S01", "starting with a letter or digit"),
    ],
)
def test_subject_ids_are_short_and_start_with_a_letter_or_digit(tmp_path, raw_root, subject, why):
    message = _problem(_tsv(tmp_path, f"{subject}\tS01.c3d\t\t\t"), raw_root)
    assert f"line 2: subject: {subject[:20]!r}"[:-1] in message
    assert why in message


def test_a_64_character_subject_is_accepted(tmp_path, raw_root):
    assert list(load_cohort(_tsv(tmp_path, f"{'S' * 64}\tS01.c3d\t\t\t"), raw_root)) == ["S" * 64]


def test_a_path_too_long_for_the_file_system_is_a_sheet_problem(tmp_path, raw_root):
    message = _problem(_tsv(tmp_path, f"S01\t{'n' * 300}.c3d\t\t\t"), raw_root)
    assert "line 2: raw path is too long for the file system" in message


@pytest.mark.parametrize("column", ["rate_hz", "leg_length_mm"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308"])
def test_every_number_of_the_sheet_is_finite_and_in_range(tmp_path, raw_root, column, value):
    cells = {"rate_hz": "", "leg_length_mm": "", column: value}
    row = f"S01\tS01.c3d\t{cells['rate_hz']}\t{cells['leg_length_mm']}\t"
    message = _problem(_tsv(tmp_path, row), raw_root)
    assert f"line 2: {column}: " in message
    assert "not a finite number" in message or "is not allowed" in message


def test_a_cycle_number_of_a_thousand_digits_is_a_sheet_problem(tmp_path, raw_root):
    header = "subject\traw\texclude_cycles"
    message = _problem(_tsv(tmp_path, f"S01\tS01.c3d\t3;{'9' * 5000}", header=header), raw_root)
    assert "line 2: exclude_cycles: '3;999" in message and "positive cycle numbers" in message


def test_quotes_in_a_tab_separated_sheet_are_text(tmp_path, raw_root):
    sheet = _tsv(tmp_path, 'S01\tS01.c3d\t\t\t"started late', 'S02\tS02.trc\t\t\tsaid "stop" #2')
    units = load_cohort(sheet, raw_root)
    assert units["S01"].notes == '"started late' and units["S02"].notes == 'said "stop" #2'


def test_undecodable_bytes_are_one_line_naming_the_sheet_and_line(tmp_path, raw_root):
    sheet = tmp_path / "subjects.tsv"
    sheet.write_bytes(
        f"{HEADER}\nS01\tS01.c3d\t\t\tok\n".encode() + b"S02\tS02.trc\t\t\tJ\xfcrgen\n"
    )
    message = _problem(sheet, raw_root)
    assert message == (
        f"{sheet}: line 3: byte 0xfc is not UTF-8 text; save the sheet as UTF-8 (a spreadsheet's "
        "'Text, UTF-8' or 'CSV UTF-8')"
    )


def test_every_problem_at_once_in_line_order(tmp_path, raw_root):
    sheet = _tsv(
        tmp_path,
        "S01\tS01.c3d\t\t\t",
        "--help\tS02.trc\t\t\t",
        "S03\tS01.c3d\tnan\t\t",
        "S04\tS01.c3d\t\t\tnote\textra cell",
    )
    message = _problem(sheet, raw_root)
    assert message.startswith(f"{sheet}: 3 problem(s): line 3: subject: '--help'")
    assert message.index("line 4: rate_hz: nan is not a finite number") < message.index(
        "line 5: 6 cells but the header names 5 columns (a tab inside a cell?)"
    )


def test_a_sheet_saved_as_csv_is_read_like_a_tsv(tmp_path, raw_root):
    tsv = load_cohort(_tsv(tmp_path, "S01\tS01.c3d\t\t900\tfirst, calm"), raw_root)
    sheet = tmp_path / "subjects.csv"
    sheet.write_text(
        'subject,raw,rate_hz,leg_length_mm,notes\nS01,S01.c3d,,900,"first, calm"\n',
        encoding="utf-8",
    )
    assert repr(load_cohort(sheet, raw_root)) == repr(tsv)


def test_a_csv_row_with_an_open_quote_or_a_stray_comma_is_named_by_line(tmp_path, raw_root):
    sheet = tmp_path / "subjects.csv"
    sheet.write_text(
        'subject,raw,notes\nS01,S01.c3d,ok\nS02,S02.trc,"open\nS03,S01.c3d,a, b\n',
        encoding="utf-8",
    )
    message = _problem(sheet, raw_root)
    assert "line 3: unexpected end of data (a quote that is not closed?)" in message
    assert "line 4: 4 cells but the header names 3 columns (a comma inside a cell?" in message


def test_a_sheet_with_neither_tabs_nor_commas_says_use_tabs_or_commas(tmp_path, raw_root):
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text("subject raw\nS01 S01.c3d\n", encoding="utf-8")
    assert _problem(sheet, raw_root).endswith("use tabs or commas (save the sheet as TSV or CSV)")


@pytest.mark.slow
def test_the_workflow_says_one_line_for_a_hostile_sheet(tmp_path):
    root = tmp_path / "repo"
    root.mkdir()
    shutil.copy2(REPO / "Snakefile", root / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, root / folder, ignore=ignore)
    (root / "raw").mkdir()
    (root / "raw/S01.c3d").write_text("placeholder")
    (root / "config/hostile.tsv").write_text(
        f"subject\traw\tnotes\n{'S' * 300}\tS01.c3d\t\n--help\tS01.c3d\t\n"
        f'S03\t{"n" * 300}.c3d\t\nS04\tS01.c3d\t"unclosed\n',
        encoding="utf-8",
    )
    done = subprocess.run(
        [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local", "-n",
         "--config", "cohort=config/hostile.tsv", "raw_root=raw"],
        cwd=root, env={**os.environ, "PYTHONPATH": str(REPO / "workflow/src")},
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    lines = [x for x in done.stderr.splitlines() if not x.startswith("Using profile")]
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-3000:]
    assert lines[0].startswith("config/hostile.tsv: 3 problem(s): line 2: subject: ")
    assert "line 3: subject: '--help'" in lines[0]
    assert "line 4: raw path is too long for the file system" in lines[0]
