"""Words for a coordinator, as headless Chromium shows the pages: the report's title names the
session and trials, it opens with a plain sentence and a table of contents whose links land on
their sections, the tables carry a key, ω reads in Hz and seconds, both point-to-point lines of
the displacement plots are visible, and summary.csv's numbers are rounded to what they mean."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from cohort_pages import demo_sheet, run_units
from headless import chromium, needs_chromium
from waistmodel.report.cohort import SUMMARY_DIGITS


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("words")
    run_units(demo_sheet(root, ("S02", "S03"), n_subjects=3), root / "results")
    return root / "results"


@pytest.fixture(scope="module")
def browser():
    with chromium() as launched:
        yield launched


def open_page(browser, path):
    view = browser.new_page(viewport={"width": 1280, "height": 900})
    view.goto(path.as_uri())
    return view


@needs_chromium
def test_the_title_names_the_session_and_the_trials(results, browser):
    titles = {}
    for unit in ("S03/pre", "S03/post", "S02"):
        view = open_page(browser, results / unit / "report.html")
        titles[unit] = (view.title(), view.inner_text("h1"))
        view.close()
    assert titles["S03/pre"] == ("Waist model report — S03, session pre",) * 2
    assert titles["S03/post"] == ("Waist model report — S03, session post",) * 2
    assert titles["S02"][1] == "Waist model report — S02 (trials t1, t2)"
    view = open_page(browser, results / "S03/progress.html")
    rows = view.eval_on_selector("table", "t => [...t.tBodies[0].rows].map(r => r.innerText)")
    assert [row.split("\t")[:2] for row in rows] == [["pre", "1"], ["post", "1"]]
    view = open_page(browser, results / "cohort/summary.html")
    cells = view.eval_on_selector_all(
        "tbody tr", "rs => rs.map(r => [...r.cells].slice(0, 3).map(c => c.innerText))"
    )
    assert cells == [["S02", "", "2 (t1, t2)"], ["S03", "pre", "1"], ["S03", "post", "1"]]


@needs_chromium
def test_the_report_opens_with_a_sentence_and_contents_that_land_on_their_sections(
    results, browser
):
    view = open_page(browser, results / "S03/post/report.html")
    lead = view.inner_text("p.lead")
    assert lead.startswith("This report describes how S03's waist moved while twisting")
    assert "training path" in lead and "cable schedule" in lead
    # the sentence and the contents come before the verdict
    order = view.evaluate(
        "() => [...document.querySelectorAll('p.lead, nav.toc, .verdict')].map(e => e.className"
        " || e.tagName)"
    )
    assert order[:2] == ["lead", "toc"] and order[2].startswith("verdict"), order
    links = view.eval_on_selector_all("nav.toc a", "as => as.map(a => a.getAttribute('href'))")
    headings = view.eval_on_selector_all("h2", "hs => hs.map(h => '#' + h.id)")
    assert links == headings and len(links) >= 10  # every section, in page order
    for href in (links[2], links[-1]):
        view.click(f'nav.toc a[href="{href}"]')
        view.wait_for_function(  # scrolled to the top, or as far as the page goes
            "id => { const top = document.getElementById(id).getBoundingClientRect().top;"
            " return top > -2 && (top < 2 || scrollY + innerHeight >= document.body.scrollHeight"
            " - 2) && top < innerHeight; }",
            arg=href[1:],
        )
        assert view.evaluate("() => location.hash") == href


REPORT_TERMS = ("H", "ka, kb", "j_max", ">3σ", "(min), (max)", "a'x, a'y", "α_max", "margin")
SUMMARY_TERMS = ("H", "ka, kb", "j_max", "a'x, a'y", "cycles kept", "status", "verdict")


@needs_chromium
@pytest.mark.parametrize(
    ("page", "terms"), [("S02/report.html", REPORT_TERMS), ("cohort/summary.html", SUMMARY_TERMS)]
)
def test_the_tables_have_a_key(results, browser, page, terms):
    view = open_page(browser, results / page)
    keyed = view.eval_on_selector_all("dl.key dt", "ds => ds.map(d => d.innerText)")
    assert set(terms) <= set(keyed), set(terms) - set(keyed)
    meaning = view.eval_on_selector_all("dl.key dd", "ds => ds.map(d => d.innerText)")
    assert all(len(text) > 10 for text in meaning)


@needs_chromium
def test_omega_reads_in_hz_and_seconds_rad_per_sample_only_as_a_detail(results, browser):
    view = open_page(browser, results / "S02/report.html")
    headers = view.eval_on_selector_all("th", "ts => ts.map(t => t.innerText)")
    assert "ω (Hz)" in headers and "period (s)" in headers
    assert not any("rad/sample" in h for h in headers)
    holders = view.evaluate(
        "() => [...document.querySelectorAll('p, dd, td, figcaption')]"
        ".filter(e => e.innerText.includes('rad/sample')).map(e => e.innerText)"
    )
    assert holders and all(text.startswith("Detail:") for text in holders), holders
    model = json.loads((results / "S02/model.json").read_text())
    facts = view.inner_text("body")
    assert f"{model['period_s']:.2f} s per revolution" in facts


DETECT_LINES = """img => {
  const canvas = document.createElement('canvas');
  canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
  const context = canvas.getContext('2d');
  context.drawImage(img, 0, 0);
  // the displacement row (below the legend, above the velocity row)
  const top = Math.round(0.06 * img.naturalHeight), bottom = Math.round(0.27 * img.naturalHeight);
  const data = context.getImageData(0, top, img.naturalWidth, bottom - top).data;
  let blue = 0, green = 0;
  for (let i = 0; i < data.length; i += 4) {
    const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
    if (b > r + 80 && b > g + 30) blue += 1;
    if (g > r + 60 && g > b + 60) green += 1;
  }
  return [blue, green];
}"""


@needs_chromium
def test_both_point_to_point_lines_show_in_the_displacement_plots(results, browser):
    """The quintic (blue) and the cycloid (green) nearly coincide; both must be seen."""
    view = open_page(browser, results / "S03/pre/report.html")
    blue, green = view.eval_on_selector('figure[data-figure="methods"] img', DETECT_LINES)
    # one plain line over ~3 x 250 px of curve gives ~1,000 pixels; hidden gives ~0
    assert blue > 500 and green > 500, (blue, green)


def test_summary_csv_is_rounded_to_what_its_numbers_mean(results):
    text = pd.read_csv(results / "cohort/summary.csv", dtype=str, keep_default_na=False)
    numbers = pd.read_csv(results / "cohort/summary.csv")
    for column, digits in SUMMARY_DIGITS.items():
        cells = [c for c in text[column] if c]
        assert cells, column
        assert all(len(c.partition(".")[2]) <= digits for c in cells), (column, cells)
    row = numbers[(numbers["subject"] == "S03") & (numbers["session"] == "post")].iloc[0]
    model = json.loads((results / "S03/post/model.json").read_text())
    assert row["amplitude_x_mm"] == round(model["amplitude_x_mm"], 1)
    assert row["omega_hz"] == round(model["omega_hz"], 3)
    assert model["amplitude_x_mm"] != round(model["amplitude_x_mm"], 1)  # the JSON keeps it all
