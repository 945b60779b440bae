"""Self-contained, deterministic HTML pages: escaped text, tables and embedded PNG figures.

Every string that reaches a page goes through :func:`esc`; figures are PNG data URIs written with
fixed metadata, so the same data gives the same bytes.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from waistmodel.figures import png_bytes

__all__ = [
    "Html",
    "Page",
    "count_cells",
    "esc",
    "number",
    "pair_cells",
    "table_html",
    "unit_name",
    "without_volatile",
]

_VOLATILE = re.compile(r"<span data-volatile>[^<]*</span>")

_STYLE = """
body{font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d2733;
background:#f6f7f9}
main{max-width:1100px;margin:0 auto;padding:24px 28px 60px;background:#fff;min-height:100vh}
main.wide-page{max-width:none}main.wide-page table{width:100%}
main.wide-page td.l:nth-last-child(-n+2){min-width:10em}main.wide-page th{white-space:normal}
h1{font-size:26px;margin:0 0 4px}
h2{font-size:19px;margin:34px 0 10px;border-bottom:2px solid #e3e7ec;
padding-bottom:4px}h3{font-size:16px;margin:20px 0 8px}
.sub{color:#5b6775;margin:0 0 18px}
table{border-collapse:collapse;margin:8px 0 14px;font-size:13.5px}
th,td{border:1px solid #d9dee5;padding:3px 8px;text-align:right;white-space:nowrap}
th{background:#eef1f5}td.l,th.l{text-align:left;white-space:normal}
tr.bad td{background:#fdecec}tr.warn td{background:#fff6e0}
figure{margin:10px 0 22px}figure img{max-width:100%;border:1px solid #e3e7ec}
figcaption{color:#5b6775;font-size:13px}
.verdict{padding:10px 14px;border-radius:6px;font-weight:600;margin:10px 0;font-size:17px}
.verdict .warning{display:block;margin:8px -4px 0;padding:7px 10px;background:#fff3cd;
color:#6b4200;border-left:5px solid #e0a800;font-size:15px}
.wide{overflow-x:auto;max-width:100%}
.ok{background:#e6f5ea;color:#145c2a}.fail{background:#fdecec;color:#8a1c1c}
.uncertain{background:#fff3cd;color:#6b4200;border:2px solid #e0a800}
.stale{background:#8a1c1c;color:#fff;padding:12px 16px;margin:0 0 14px;border-radius:6px;
font-weight:700;font-size:16px}
dl.facts{display:grid;grid-template-columns:max-content auto;gap:2px 16px;margin:8px 0}
dl.facts dt{color:#5b6775}dl.facts dd{margin:0}
.note{color:#5b6775;font-size:13px}
.warning-note{background:#fff3cd;color:#6b4200;border-left:5px solid #e0a800;padding:6px 10px;
font-weight:600}
.lead{font-size:16px;margin:0 0 14px}
nav.toc{background:#f3f5f8;border:1px solid #e3e7ec;border-radius:6px;padding:8px 14px;
margin:0 0 18px;font-size:14px}nav.toc ol{margin:4px 0 0;padding-left:22px;columns:2}
dl.key{display:grid;grid-template-columns:max-content auto;gap:1px 14px;margin:4px 0 16px;
font-size:13px;color:#3d4957}dl.key dt{font-weight:600}dl.key dd{margin:0}
.key-title{font-size:13px;font-weight:600;color:#5b6775;margin:6px 0 0}
"""


class Html(str):
    """An HTML fragment built only from escaped pieces: placed on a page as it is."""


def esc(value: object) -> str:
    """HTML-escape any value's text (marker labels, subject IDs and metadata are untrusted)."""
    if isinstance(value, Html):
        return value
    return html.escape(str(value), quote=True)


def without_volatile(page: str) -> str:
    """A page's HTML without the text marked volatile (:meth:`Page.volatile`), for comparing
    two runs on the same inputs."""
    return _VOLATILE.sub("<span data-volatile></span>", page)


def number(value: object, digits: int = 4, unit: str = "") -> str:
    """A number formatted for a report cell (``—`` for missing), with its unit."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        text = str(int(value))
    elif isinstance(value, float | np.floating):
        text = f"{float(value):.{digits}g}" if abs(value) >= 1e5 else f"{float(value):.{digits}f}"
        if text.startswith("-") and float(text) == 0:
            text = text[1:]  # a value that rounds to zero is shown as 0.0000, never -0.0000
    else:
        return esc(value)
    return esc(f"{text} {unit}".strip())


def count_cells(counts, totals, rejected=None) -> list[str]:
    """``k of n`` cycles kept per row of two count columns (``—`` where the count is missing),
    and the rejected cycles by primary reason where ``rejected`` (one text per row, as
    ``summary.csv``'s ``cycles_rejected``) gives them: ``12 of 14 (1 incomplete cycle, 1 >3σ)``."""
    why = [None] * len(counts) if rejected is None else list(rejected)
    return [
        "—" if pd.isna(k) else f"{k} of {n}" + (f" ({r})" if isinstance(r, str) and r else "")
        for k, n, r in zip(counts, totals, why, strict=True)
    ]


def unit_name(subject: str, session: str | None = None, trials: Sequence[str] = ()) -> str:
    """A model unit as every page names it: the subject, the session, the trials (when the unit
    has several, or its one trial has a label of its own).

    >>> unit_name("S03", "post", ["1", "2"])
    'S03, session post (trials 1, 2)'
    >>> unit_name("S01", None, ["1"])
    'S01'
    """
    text = str(subject) + (f", session {session}" if session else "")
    trials = [str(t) for t in trials or ()]
    if len(trials) > 1:
        text += f" (trials {', '.join(trials)})"
    elif trials and trials[0] != "1":
        text += f" (trial {trials[0]})"
    return text


def pair_cells(first, second) -> list[str]:
    """``a, b`` to two decimals per row of two number columns (``—`` where missing)."""
    return ["—" if pd.isna(a) else f"{a:.2f}, {b:.2f}" for a, b in zip(first, second, strict=True)]


def table_html(
    frame: pd.DataFrame | Mapping[str, Sequence],
    digits: int | dict[str, int] = 4,
    row_class: Sequence[str] | None = None,
    left: Iterable[str] = (),
    links: dict[str, Sequence[str | None]] | None = None,
) -> str:
    """An escaped HTML table of ``frame``: a DataFrame, or a dict of columns (name -> one value
    per row, Python or numpy scalars). The column names are the header; each cell is
    :func:`number` of its value.

    ``links`` maps a column to one href (or None) per row: those cells become links.
    """
    if isinstance(frame, Mapping):
        columns = list(frame)
        records = list(zip(*frame.values(), strict=True))
    else:  # a DataFrame's rows as Python scalars
        columns = list(frame.columns)
        records = list(frame.itertuples(index=False))
    left = set(left)
    head = "".join(
        f'<th class="l">{esc(c)}</th>' if c in left else f"<th>{esc(c)}</th>" for c in columns
    )
    rows = []
    for index, record in enumerate(records):
        cells = []
        for column, value in zip(columns, record, strict=True):
            d = digits.get(column, 4) if isinstance(digits, dict) else digits
            cls = ' class="l"' if column in left else ""
            text = number(value, d)
            href = (links or {}).get(column, [None] * len(records))[index]
            if href:
                text = f'<a href="{esc(href)}">{text}</a>'
            cells.append(f"<td{cls}>{text}</td>")
        cls = f' class="{esc(row_class[index])}"' if row_class and row_class[index] else ""
        rows.append(f"<tr{cls}>{''.join(cells)}</tr>")
    body = f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    return f'<div class="wide">{body}</div>'  # a wide table scrolls inside its column


class Page:
    """Build a report page section by section; :meth:`html` gives the complete document."""

    def __init__(
        self, title: str, subtitle: str = "", wide: bool = False, contents: bool = False
    ) -> None:
        self.title = title
        self.wide = wide  # a page of wide tables (the cohort summary) uses the window's width
        self.parts: list[str] = [f"<h1>{esc(title)}</h1>"]
        if subtitle:
            self.parts.append(f'<p class="sub">{esc(subtitle)}</p>')
        # with ``contents``, :meth:`html` puts a table of contents of the h2 sections where
        # :meth:`contents_here` was called (default: after the title)
        self.sections: list[tuple[str, str]] | None = [] if contents else None
        self._contents_at = len(self.parts)

    def contents_here(self) -> None:
        """Place the table of contents here (after the parts added so far)."""
        self._contents_at = len(self.parts)

    def heading(self, text: str, level: int = 2) -> None:
        """A section heading; an h2 of a page with contents gets an anchor and a contents line."""
        if level == 2 and self.sections is not None:
            anchor = f"s{len(self.sections) + 1}-" + re.sub(r"[^a-z0-9]+", "-", text.lower())[:40]
            anchor = anchor.strip("-")
            self.sections.append((anchor, text))
            self.parts.append(f'<h2 id="{esc(anchor)}">{esc(text)}</h2>')
            return
        self.parts.append(f"<h{level}>{esc(text)}</h{level}>")

    def key(self, items: Iterable[tuple[str, str]], title: str = "Key") -> None:
        """A short legend of the abbreviations a table or figure above uses: term, meaning."""
        body = "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in items)
        self.parts.append(f'<p class="key-title">{esc(title)}</p><dl class="key">{body}</dl>')

    def paragraph(self, text: str, cls: str = "") -> None:
        attr = f' class="{esc(cls)}"' if cls else ""
        self.parts.append(f"<p{attr}>{esc(text)}</p>")

    def facts(self, items: Iterable[tuple[str, object]]) -> None:
        body = "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in items)
        self.parts.append(f'<dl class="facts">{body}</dl>')

    def table(self, frame: pd.DataFrame | Mapping[str, Sequence], **kwargs) -> None:
        """A table (:func:`table_html`)."""
        self.parts.append(table_html(frame, **kwargs))

    def figure(self, fig, caption: str, name: str) -> None:
        """A matplotlib figure, drawn here and embedded as PNG."""
        self.image(png_bytes(fig), caption, name)

    def image(self, png: bytes, caption: str, name: str) -> None:
        """A PNG picture embedded in the page (a data URI: the page stays one file)."""
        uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        self.parts.append(
            f'<figure data-figure="{esc(name)}"><img alt="{esc(caption)}" src="{uri}">'
            f"<figcaption>{esc(caption)}</figcaption></figure>"
        )

    def verdict(
        self, ok: bool, text: str, warnings: Iterable[str] = (), state: str | None = None
    ) -> None:
        """The verdict box; ``warnings`` are shown inside it, as loud as the verdict; ``state``
        (``ok``, ``fail`` or ``uncertain``) overrides the colour ``ok`` gives."""
        lines = "".join(f'<span class="warning">{esc(w)}</span>' for w in warnings)
        state = state or ("ok" if ok else "fail")
        self.parts.append(f'<div class="verdict {state}">{esc(text)}{lines}</div>')

    def link(self, text: str, href: str, before: str = "") -> None:
        """A paragraph ``before`` followed by a link."""
        self.parts.append(f'<p>{esc(before)}<a href="{esc(href)}">{esc(text)}</a></p>')

    @staticmethod
    def volatile(text: str) -> Html:
        """Text that differs between two runs on the same inputs (a time), marked so that
        output comparisons can leave it out."""
        return Html(f"<span data-volatile>{esc(text)}</span>")

    def raw(self, fragment: str) -> None:
        """Append an HTML fragment built only from escaped pieces."""
        self.parts.append(fragment)

    def _contents(self) -> str:
        items = "".join(f'<li><a href="#{esc(a)}">{esc(t)}</a></li>' for a, t in self.sections)
        head = '<nav class="toc" aria-label="Contents"><strong>Contents</strong>'
        return f"{head}<ol>{items}</ol></nav>"

    def html(self) -> str:
        main = '<main class="wide-page">' if self.wide else "<main>"
        parts = list(self.parts)
        if self.sections:
            parts.insert(self._contents_at, self._contents())
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{esc(self.title)}</title><style>{_STYLE}</style></head>"
            f"<body>{main}{''.join(parts)}</main></body></html>\n"
        )
