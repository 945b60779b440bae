"""The paper page (``results/paper/report.html``): every reproduced number of the paper beside
ours, and Tables 1-2 row by row, from what ``waistmodel paper`` computed."""

from __future__ import annotations

import pandas as pd

from waistmodel.report.page import Page

__all__ = ["paper_page"]


def paper_page(comparison: pd.DataFrame, tables: pd.DataFrame) -> str:
    """The paper re-run as one HTML page: every reproduced number and each table row."""

    page = Page(
        "Paper re-run: Li, Zi, Sun, Zhao, CJME 36:96 (2023)",
        "Every number of the paper that waistmodel reproduces, computed by running our code on the "
        "paper's inputs, beside the printed value.",
    )
    page.heading("Reproduced numbers")
    page.table(comparison, digits=4, left=["quantity", "unit", "note"])
    page.heading("Tables 1–2: our decision beside the printed removal label, row by row")
    page.paragraph(
        "Rows where our rule and the print differ are highlighted; the note says why. The paper's "
        "labels do not line up with one reproducible rule (see the deviations in the "
        "documentation, Method)."
    )
    shown = tables[
        [
            "table",
            "axis",
            "cycle",
            "a0",
            "amplitude",
            "r2",
            "paper_label",
            "ours_kept",
            "ours_reason",
            "ours_set_aside",
            "agrees",
            "note",
        ]
    ]
    page.table(
        shown,
        digits={"a0": 4, "amplitude": 4, "r2": 4},
        row_class=["" if a else "warn" for a in shown["agrees"]],
        left=["table", "axis", "paper_label", "ours_reason", "ours_set_aside", "note"],
    )
    return page.html()
