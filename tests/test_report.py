"""Reports people read: one subject end to end, the cohort summary, the paper page, in Chromium."""

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from headless import chromium, needs_chromium
from waistmodel.cli import main
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.outputs import read_parquet, result_path
from waistmodel.report.cohort import run_summary
from waistmodel.report.page import table_html, without_volatile
from waistmodel.report.subject import CABLE_COLUMNS, subject_report
from waistmodel.report.tables import read_columns, read_csv_floats, read_cycles

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = "<script>alert('x')</script>"


def cli(*args: str) -> None:
    assert main([str(a) for a in args]) == 0, args


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One demo subject through every stage, its waist markers carrying hostile labels."""
    root = tmp_path_factory.mktemp("report")
    spec = synth.demo_specs(6)[4]  # the cross layout mapped in the sheet: labels are free text
    trial = synth.simulate(spec)
    labels = [f"{HOSTILE}{i}" if i < 4 else lab for i, lab in enumerate(trial["labels"])]
    raw = write_trial(root / "S05.csv", trial["time_s"], labels, trial["points_mm"])
    mapping = ",".join(f"{r}={labels[i]}" for i, r in enumerate(("front", "back", "left", "right")))
    results = root / "results"
    subject = results / "S05"

    def record(stage: str, subject_id: str = "S05") -> list[str]:
        return ["--record", result_path("record", results, unit=subject_id, stage=stage)]

    cli("ingest", raw, "--out", subject, "--markers", mapping, *record("ingest"))
    cli("model", subject, *record("model"))
    cli("plan", "--model", subject / "model.json", "--out", subject / "plan", *record("plan"))
    cli(
        "cables",
        subject / "plan",
        "--robot",
        ROOT / "config/robot.yaml",
        "--out",
        subject / "cables.csv",
        *record("cables"),
    )
    cli("report", subject, "--note", f"SYNTHETIC {HOSTILE}", *record("report"))
    # a second subject whose ingest failed: its record holds the one-line reason
    broken = root / "S99.c3d"
    broken.write_bytes(b"")
    assert (
        main(["ingest", str(broken), "--out", str(results / "S99"), *record("ingest", "S99")]) == 2
    )
    sheet = root / "subjects.tsv"
    sheet.write_text(
        "subject\traw\tnotes\nS05\traw/S05.csv\tSYNTHETIC\nS99\traw/S99.c3d\tbroken capture\n"
    )
    run_summary(results, sheet)
    cli("paper", "--out", root / "results" / "paper", "--tables", ROOT / "config/paper")
    return root / "results"


def test_report_is_self_contained_and_escapes_untrusted_text(results):
    html = (results / "S05" / "report.html").read_text(encoding="utf-8")
    assert HOSTILE not in html
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt;0" in html  # the front label
    assert "SYNTHETIC &lt;script&gt;" in html
    assert 'src="http' not in html and "<link" not in html  # nothing fetched from outside
    # the uncertainty, carried to the cable verdict
    assert "95 % interval" in html and "Corners of the amplitude box" in html
    assert "robust verdict over the amplitude box: PASS" in html and "record at least" in html
    assert html.count("data:image/png;base64,") == 7
    for heading in (
        "Safety verdict",
        "Cycles and rationality judgments",
        "Feature points",
        "Three planning methods",
        "Fig. 8",
        "Fig. 9",
        "Fig. 11",
        "Fig. 12",
    ):
        assert heading in html.replace("feature points", "Feature points")


def test_report_is_deterministic(results):
    first = (results / "S05" / "report.html").read_text(encoding="utf-8")
    again = subject_report(results / "S05", note=f"SYNTHETIC {HOSTILE}")
    assert without_volatile(again) == without_volatile(first)
    assert first.count("<span data-volatile>") == 1  # the time it was written, nothing else


def _same(a, b) -> bool:
    """Equal values and dtype kind, NaN equal to NaN, floats compared bit for bit."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        return a.dtype == b.dtype and np.array_equal(a.view(np.int64), b.view(np.int64))
    return a.dtype.kind == b.dtype.kind and np.array_equal(a, b)


@pytest.mark.parametrize(
    "name",
    ["pelvis.parquet", "plan/trajectory.parquet", "plan/grid.parquet", "plan/methods.parquet"],
)
def test_the_report_reads_a_table_as_pandas_does(results, name):
    frame, meta = read_parquet(results / "S05" / name)
    columns, meta_read = read_columns(results / "S05" / name)
    assert meta_read == meta and list(columns) == list(frame.columns)
    for column in frame.columns:
        assert _same(columns[column], frame[column].to_numpy()), column
    if name == "plan/grid.parquet":
        assert np.isnan(columns["j_max"]).any()  # nulls read as NaN


def test_the_report_reads_its_csv_files_as_pandas_does(results):
    cables = pd.read_csv(results / "S05" / "cables.csv", usecols=CABLE_COLUMNS)
    read = read_csv_floats(results / "S05" / "cables.csv", CABLE_COLUMNS)
    assert all(_same(read[c], cables[c].to_numpy(float)) for c in CABLE_COLUMNS)
    cycles = pd.read_csv(results / "S05" / "cycles.csv", dtype={"trial": str})
    rows = read_cycles(results / "S05" / "cycles.csv")
    assert len(rows) == len(cycles) and list(rows[0]) == list(cycles.columns)
    for column in cycles.columns:
        values = [row[column] for row in rows]
        if cycles[column].dtype.kind in "fiub":
            assert _same(values, cycles[column].to_numpy()), column
            assert type(values[0]) is type(cycles[column].tolist()[0]), column
        else:
            assert values == cycles[column].fillna("").tolist(), column


def test_a_table_of_columns_reads_as_the_same_dataframe():
    columns = {
        "name": ["a", "<b>", "c"],
        "count": [1, 20, -3],
        "value": [1.23456, float("nan"), 123456.789],
        "maybe": [None, 2.5, None],
        "flag": [True, False, True],
        "mixed": [True, None, "text"],
        "numpy": [np.float64(0.5), np.int64(7), np.bool_(False)],
    }
    options = dict(digits={"value": 2}, row_class=["", "bad", ""], left=["name"])
    links = {"name": ["x.html", None, "<y>.html"]}
    assert table_html(columns, links=links, **options) == table_html(
        pd.DataFrame(columns), links=links, **options
    )


def test_cohort_summary_lists_failures_with_their_reason(results):
    table = pd.read_csv(results / "cohort" / "summary.csv")
    assert list(table["subject"]) == ["S05", "S99"]
    done, failed = table.iloc[0], table.iloc[1]
    assert done["status"] == "complete" and done["verdict"] == "pass"
    assert 0 < done["ka"] <= 1 and 0.5 <= done["kb"] <= 1.5
    assert done["cycles_kept"] <= done["cycles_total"]
    assert failed["status"] == "failed"
    assert failed["stage"] == "ingest"
    assert (
        failed["reason"]
        == f"ingest: {results.parent / 'S99.c3d'}: empty file (0 bytes); export the capture again"
    )
    assert failed["notes"] == "broken capture"
    assert np.isnan(failed["amplitude_x_mm"])
    html = (results / "cohort" / "summary.html").read_text()
    assert (
        '<a href="../S05/report.html">S05</a>' in html and "1 complete, 1 failed, 0 stale" in html
    )
    assert '<a href="../logs/S99/ingest.log">failed at ingest</a>' in html
    assert "Robot geometry ASSUMED" in html and "pass (assumed geometry)" in html


def test_paper_page_lists_the_reproduced_numbers(results):
    comparison = pd.read_csv(results / "paper" / "comparison.csv")
    ka = comparison[comparison["quantity"].str.startswith("optimum ka")].iloc[0]
    assert float(ka["ours"]) == pytest.approx(0.32)
    assert "report.html" in os.listdir(results / "paper")


@needs_chromium
@pytest.mark.parametrize(
    ("page", "figures"),
    [("S05/report.html", 7), ("cohort/summary.html", 0), ("paper/report.html", 0)],
)
def test_pages_load_in_headless_chromium(results, page, figures, tmp_path):
    with chromium() as browser:
        view = browser.new_page(viewport={"width": 1200, "height": 900})
        errors: list[str] = []
        view.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        view.on("pageerror", lambda e: errors.append(str(e)))
        view.goto((results / page).as_uri())
        images = view.eval_on_selector_all(
            "img", "els => els.map(e => [e.complete, e.naturalWidth, e.naturalHeight])"
        )
        shot = tmp_path / (page.replace("/", "_") + ".png")
        view.screenshot(path=str(shot), full_page=True)
        scripts = view.eval_on_selector_all("script", "els => els.length")
    assert errors == []
    assert scripts == 0  # hostile labels stayed text
    assert len(images) == figures
    assert all(done and w > 100 and h > 100 for done, w, h in images)
    assert shot.stat().st_size > 10_000


@needs_chromium
def test_the_summary_reads_without_side_scrolling_at_1280_px(results):
    with chromium() as browser:
        view = browser.new_page(viewport={"width": 1280, "height": 900})
        view.goto((results / "cohort/summary.html").as_uri())
        widths = view.evaluate(
            "() => [document.documentElement.scrollWidth, ...[...document.querySelectorAll("
            "'div.wide')].map(d => d.scrollWidth - d.clientWidth)]"
        )
    assert widths[0] <= 1280 and all(extra <= 0 for extra in widths[1:]), widths


def test_the_paper_page_prints_no_negative_zero_and_one_spelling_of_units(results):
    html = (results / "paper" / "report.html").read_text(encoding="utf-8")
    assert not re.search(r">-0\.0+<", html)
    assert "mm/s^3" not in html and "mm/s³" in html
