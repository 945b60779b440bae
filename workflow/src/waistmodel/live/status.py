"""What the coordinator sees during a live check: the terminal status line and the live page
(plain HTML that reloads itself every second, the path drawn as inline SVG; no script, no
network), with the same state as JSON beside the page."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import numpy as np

from waistmodel.outputs import to_jsonable

__all__ = ["ENOUGH", "page_html", "rejections", "status_line", "status_record", "write_page"]

ENOUGH = "enough — the volunteer may stop"


def rejections(state: dict) -> list[dict]:
    """The rejected cycles, one entry per cycle (its axes' reasons joined); the cycle still in
    progress (the last, not yet closed by a full revolution) is marked ``in_progress``."""
    cycles = state.get("cycles")
    if cycles is None:
        return []
    complete = state.get("cycles_complete", 0)
    out: dict[int, dict] = {}
    for row in cycles.itertuples(index=False):
        if row.kept_on_axis:
            continue
        entry = out.setdefault(
            int(row.cycle), {"cycle": int(row.cycle), "reasons": [], "in_progress": False}
        )
        entry["reasons"].append(f"{row.reason} ({row.axis})")
        entry["in_progress"] = int(row.cycle) > complete
    return list(out.values())


def _interval(state: dict, axis: str) -> str:
    model = state["model"]
    mean = model[f"amplitude_{axis}_mm"]
    ci = (model.get("ci95") or {}).get(f"amplitude_{axis}_mm")
    if ci is None:
        return f"a'{axis} {mean:.1f} mm"
    return (
        f"a'{axis} {mean:.1f} mm [{ci[0]:.1f}, {ci[1]:.1f}] (±{50 * (ci[1] - ci[0]) / mean:.1f} %)"
    )


def status_record(state: dict, elapsed_s: float, samples: int, stream: str, note: str) -> dict:
    """The state as the page's JSON: counts, amplitudes and intervals, what is still needed."""
    record = {
        "stream": stream,
        "elapsed_s": round(elapsed_s, 2),
        "samples": samples,
        "frames": state.get("frames", 0),
        "stage": state.get("stage", "waiting"),
        "reason": state.get("reason"),
        "note": note,
        "enough": bool(state.get("enough")),
        "cycles_found": state.get("cycles_found", 0),
        "cycles_complete": state.get("cycles_complete", 0),
        "cycles_kept": 0,
        "cycles_rejected": [r for r in rejections(state) if not r["in_progress"]],
        "more_cycles": state.get("more_cycles"),
    }
    if state.get("stage") == "model":
        model = state["model"]
        record["cycles_kept"] = model["cycles_kept"]
        for axis in ("x", "y"):
            key = f"amplitude_{axis}_mm"
            record[key] = model[key]
            record[f"ci95_{axis}_mm"] = (model.get("ci95") or {}).get(key)
    return record


def status_line(state: dict, elapsed_s: float, note: str = "") -> str:
    """One line: time, cycles found / kept / rejected (why), a'x and a'y with intervals, what
    is still needed, or ENOUGH."""
    head = f"{elapsed_s:6.1f} s"
    if state.get("stage") != "model":
        why = state.get("reason") or "waiting for samples"
        return f"{head}  waiting: {why}" + (f"  [{note}]" if note else "")
    model = state["model"]
    done = [r for r in rejections(state) if not r["in_progress"]]
    why = "; ".join(f"{r['cycle']}: {', '.join(r['reasons'])}" for r in done)
    parts = [
        head,
        f"cycles {state['cycles_complete']} complete, {model['cycles_kept']} kept, "
        f"{len(done)} rejected" + (f" ({why})" if why else ""),
        _interval(state, "x"),
        _interval(state, "y"),
        ENOUGH.upper() if state["enough"] else f"about {state['more_cycles']} more cycle(s)",
    ]
    if state.get("reason"):
        parts.append(f"warning: {state['reason']}")
    if note:
        parts.append(f"[{note}]")
    return "  ".join(parts)


def _svg(path: list[list[float]] | None) -> str:
    """The path (subject frame, X forward up the page, Y left to the left) as inline SVG."""
    if not path:
        return '<svg width="360" height="360" role="img" aria-label="no path yet"></svg>'
    xy = np.asarray(path, dtype=float)
    half = max(10.0, float(np.max(np.abs(xy))) * 1.1)
    scale = 170.0 / half
    points = " ".join(f"{180 - y * scale:.1f},{180 - x * scale:.1f}" for x, y in xy)
    tail = " ".join(f"{180 - y * scale:.1f},{180 - x * scale:.1f}" for x, y in xy[-60:])
    return (
        '<svg width="360" height="360" viewBox="0 0 360 360" role="img" '
        'aria-label="pelvis path, seen from above">'
        '<line x1="180" y1="0" x2="180" y2="360" stroke="#ccc"/>'
        '<line x1="0" y1="180" x2="360" y2="180" stroke="#ccc"/>'
        f'<polyline id="path" points="{points}" fill="none" stroke="#4a7ab0" stroke-width="1"/>'
        f'<polyline points="{tail}" fill="none" stroke="#c0392b" stroke-width="2.5"/>'
        '<text x="184" y="14" font-size="11">forward (X)</text>'
        '<text x="4" y="176" font-size="11">left (Y)</text></svg>'
    )


def page_html(record: dict, path: list[list[float]] | None, final: bool = False) -> str:
    """The live page: reloads itself every second until the check has stopped."""
    e = html.escape
    if record["enough"]:
        verdict = f'<p id="verdict" class="enough">{e(ENOUGH)}</p>'
    elif record["stage"] == "model":
        verdict = (
            f'<p id="verdict" class="more">keep going: about {record["more_cycles"]} more '
            "cycle(s)</p>"
        )
    else:
        verdict = f'<p id="verdict" class="wait">waiting: {e(str(record["reason"] or ""))}</p>'
    rows = [
        ("elapsed", f"{record['elapsed_s']:.1f} s"),
        ("samples", f"{record['samples']}"),
        ("cycles found", f"{record['cycles_found']} ({record['cycles_complete']} complete)"),
        ("cycles kept", f"{record['cycles_kept']}"),
        ("cycles rejected", f"{len(record['cycles_rejected'])}"),
    ]
    for axis in ("x", "y"):
        mean = record.get(f"amplitude_{axis}_mm")
        ci = record.get(f"ci95_{axis}_mm")
        if mean is not None:
            shown = f"{mean:.1f} mm" + (f" [{ci[0]:.1f}, {ci[1]:.1f}]" if ci else " (no interval)")
            rows.append((f"a'{axis} (95 % interval)", shown))
    table = "".join(f"<tr><th>{e(k)}</th><td>{e(v)}</td></tr>" for k, v in rows)
    rejected = "".join(
        f"<li>cycle {r['cycle']}: {e(', '.join(r['reasons']))}</li>"
        for r in record["cycles_rejected"]
    )
    refresh = "" if final else '<meta http-equiv="refresh" content="1">'
    note = f'<p class="note">{e(record["note"])}</p>' if record.get("note") else ""
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"{refresh}<title>waistmodel live: {e(record['stream'])}</title><style>"
        "body{font-family:sans-serif;margin:1.5em;color:#222}"
        ".enough{background:#1e8449;color:#fff}.more{background:#f4d03f}.wait{background:#ddd}"
        "#verdict{font-size:1.6em;padding:.4em .6em;display:inline-block}"
        "th{text-align:left;padding-right:1em}.grid{display:flex;gap:2em;flex-wrap:wrap}"
        "</style></head><body>"
        f"<h1>Live check: {e(record['stream'])}</h1>{verdict}{note}"
        f'<div class="grid"><div>{_svg(path)}</div><div><table id="counts">{table}</table>'
        f'<h2>Rejected cycles</h2><ul id="rejected">{rejected or "<li>none</li>"}</ul>'
        "</div></div></body></html>\n"
    )


def _replace(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


def write_page(page: Path, record: dict, path: list[list[float]] | None, final: bool) -> None:
    """Write the page and its JSON beside it (``PAGE.json``), each replaced in one step."""
    _replace(page, page_html(record, path, final))
    _replace(page.with_name(page.name + ".json"), json.dumps(to_jsonable(record), indent=1))
