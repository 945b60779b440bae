"""Cohort sheet checks: every problem at once, with line numbers."""

import re

import pytest

from waistmodel.cli import options_text
from waistmodel.cohort import load_cohort, sheet_arguments
from waistmodel.errors import InputError


def write_sheet(tmp_path, rows, header="subject\traw\tmarkers\trate_hz\tleg_length_mm\tnotes"):
    sheet = tmp_path / "subjects.tsv"
    sheet.write_text("\n".join([header, *rows]) + "\n")
    return sheet


@pytest.fixture
def raw(tmp_path):
    root = tmp_path / "raw"
    root.mkdir()
    for name in ("a.c3d", "b.trc"):
        (root / name).write_text("x")
    return root


def test_good_sheet_gives_units_and_cli_options(tmp_path, raw):
    sheet = write_sheet(
        tmp_path,
        [
            f"S01\t{raw}/a.c3d\t\t\t\t",
            f"S-2_b\t{raw}/b.trc\tfront=W1,back=W2,left=W3,right=W4\t100\t912.5\tnote",
        ],
    )
    cohort = load_cohort(sheet, raw_root=raw)
    assert list(cohort) == ["S01", "S-2_b"]
    one, two = cohort["S01"].trials[0], cohort["S-2_b"].trials[0]
    assert one.leg_length_mm is None and two.leg_length_mm == 912.5
    assert (one.label, one.dir, two.dir) == ("1", "S01", "S-2_b")  # today's layout
    assert two.markers == {"front": "W1", "back": "W2", "left": "W3", "right": "W4"}
    ingest = sheet_arguments(cohort["S-2_b"])["ingest"]["S-2_b"]
    assert options_text(ingest) == (
        "--markers front=W1,back=W2,left=W3,right=W4 --rate 100.0 --leg-length 912.5"
    )
    assert options_text(sheet_arguments(cohort["S01"])["ingest"]["S01"]) == ""
    assert sheet_arguments(cohort["S01"])["report"] == {"note": None}
    assert sheet_arguments(cohort["S01"])["model"] == {
        "session": None,
        "trials": None,
        "exclude": None,
    }


def test_round_two_sheet_trials_sessions_static_and_exclusions(tmp_path, raw):
    for name in ("c.csv", "st.trc"):
        (raw / name).write_text("x")
    rows = [
        f"S01\t\tt1\t{raw}/a.c3d\t{raw}/st.trc\t3;7\t",
        f"S01\t\tt2\t{raw}/b.trc\t{raw}/st.trc\t\tsecond",
        f"S02\tpre\t\t{raw}/c.csv\t\t\t",
        f"S02\tpost\t\t{raw}/a.c3d\t\t\t",
    ]
    header = "subject\tsession\ttrial\traw\tstatic\texclude_cycles\tnotes"
    cohort = load_cohort(write_sheet(tmp_path, rows, header=header), raw_root=raw)
    assert list(cohort) == ["S01", "S02/pre", "S02/post"]
    unit = cohort["S01"]
    assert [t.dir for t in unit.trials] == ["S01/trials/t1", "S01/trials/t2"]
    assert unit.trials[0].exclude_cycles == (3, 7) and unit.trials[1].static == f"{raw}/st.trc"
    assert unit.notes == "second"
    arguments = sheet_arguments(unit)
    assert arguments["model"] == {"session": None, "trials": ["t1", "t2"], "exclude": ["t1:3;7"]}
    assert options_text(arguments["ingest"]["S01/trials/t1"]) == f"--static {raw}/st.trc"
    assert cohort["S02/post"].session == "post" and cohort["S02/post"].trials[0].dir == "S02/post"


@pytest.mark.parametrize(
    ("cells", "problem"),
    [
        (
            ("", "t1", "a.c3d", "", "3;x"),
            "exclude_cycles: '3;x' is not allowed; use positive",
        ),
        (("", "t1", "a.c3d", "", "0"), "exclude_cycles: '0' is not allowed"),
        (("", "t1", "a.c3d", "gone.trc", ""), "static file"),
        (
            ("pre post", "", "a.c3d", "", ""),
            "session: 'pre post' is not allowed; use letters",
        ),
        (("trials", "", "a.c3d", "", ""), "session 'trials' is a reserved results folder"),
    ],
)
def test_round_two_columns_are_checked(tmp_path, raw, cells, problem):
    session, trial, file, static, exclude = cells
    row = f"S01\t{session}\t{trial}\t{raw}/{file}\t{raw}/{static if static else ''}\t{exclude}"
    row = row.replace(f"\t{raw}/\t", "\t\t")
    header = "subject\tsession\ttrial\traw\tstatic\texclude_cycles"
    with pytest.raises(InputError, match=re.escape(problem)):
        load_cohort(write_sheet(tmp_path, [row], header=header), raw_root=raw)


def test_raw_cells_may_name_a_file_from_the_raw_folder(tmp_path, raw, monkeypatch):
    (raw / "mine").mkdir()
    (raw / "mine" / "c.csv").write_text("x")
    monkeypatch.chdir(tmp_path)
    sheet = write_sheet(tmp_path, ["A\tmine/c.csv", "B\traw/mine/c.csv"], header="subject\traw")
    cohort = load_cohort(sheet, raw_root="raw")
    assert cohort["A"].trials[0].raw == cohort["B"].trials[0].raw == "raw/mine/c.csv"
    outside = write_sheet(tmp_path, ["A\t../c.csv"], header="subject\traw")
    with pytest.raises(InputError, match="outside 'raw'/"):
        load_cohort(outside, raw_root="raw")


def test_all_problems_are_listed_at_once_with_line_numbers(tmp_path, raw):
    sheet = write_sheet(
        tmp_path,
        [
            f"S01\t{raw}/a.c3d\t\t\t900\t",
            f"S01\t{raw}/b.trc\t\t\t950\t",
            f"bad id!\t{raw}/a.c3d\t\t\t\t",
            f"S03\t{raw}/../outside.c3d\t\t\t\t",
            f"S04\t{raw}/missing.c3d\t\t\t\t",
            f"S05\t{raw}/a.c3d\t\tfast\t-3\t",
        ],
    )
    with pytest.raises(InputError) as caught:
        load_cohort(sheet, raw_root=raw)
    message = str(caught.value)
    assert "\n" not in message
    assert "6 problem(s)" in message
    for expected in (
        "line 2: the trials of S01 give different leg lengths (900, 950 mm)",
        "line 4: subject: 'bad id!' is not allowed",
        "line 5: raw path",
        "outside",
        "line 6: raw file",
        "does not exist",
        "line 7: rate_hz: 'fast' is not allowed; use a number > 0",
        "line 7: leg_length_mm: -3.0 is not allowed; use a number > 0",
    ):
        assert expected in message


def test_missing_and_unknown_columns_are_named(tmp_path, raw):
    sheet = write_sheet(tmp_path, [f"S01\t{raw}/a.c3d"], header="id\traw")
    with pytest.raises(InputError, match="missing column\\(s\\) subject; unknown column\\(s\\) id"):
        load_cohort(sheet, raw_root=raw)


def test_missing_sheet(tmp_path):
    with pytest.raises(InputError, match="cohort sheet not found"):
        load_cohort(tmp_path / "nope.tsv")


def test_line_numbers_count_comment_lines(tmp_path, raw):
    sheet = write_sheet(
        tmp_path,
        ["# a comment", f"bad id\t{raw}/a.c3d\t\t\t\t"],
        header="# first comment\nsubject\traw\tmarkers\trate_hz\tleg_length_mm\tnotes",
    )
    with pytest.raises(InputError, match="line 4: subject: 'bad id' is not allowed"):
        load_cohort(sheet, raw_root=raw)


def test_sheet_schema_accepts_the_demo_sheet_and_states_the_rules():
    import json
    from pathlib import Path

    import jsonschema
    import pandas as pd

    root = Path(__file__).resolve().parents[1]
    schema = json.loads((root / "workflow/schemas/subjects.schema.json").read_text())
    sheet = pd.read_csv(root / "config/subjects.tsv", sep="\t", comment="#")
    for record in sheet.to_dict("records"):
        jsonschema.validate({k: v for k, v in record.items() if not pd.isna(v)}, schema)
    for bad in (
        {"subject": "a b", "raw": "raw/x.c3d"},
        {"subject": "S1", "raw": "r", "rate_hz": -1},
    ):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)
