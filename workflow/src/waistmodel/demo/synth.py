"""The synthetic demo cohort: waist-twisting captures whose answer is known.

SYNTHETIC DATA. Every volunteer here is simulated; no person was measured. Each trial has a standing
phase, a lead-in to the ellipse, then slow counter-clockwise waist-twisting cycles with per-cycle
variation of amplitude, period and centre, measurement noise, four waist markers on a rigid
pelvis that yaws and tilts a little, hip/knee/ankle markers, short gaps in several markers, one
long gap in a single waist marker and planted abnormal cycles (a centre jump, a hurried short
cycle). Subjects are spread over CSV, TRC (Cortex layout) and C3D (ezc3d) with varied label
conventions and lab axes.
Each subject gets ``<id>.truth.json`` (true parameters and planted cycles) and
``<id>.truth.parquet`` (the true pelvis centre per frame, lab frame).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from waistmodel.cohort import SHEET_COLUMNS
from waistmodel.demo.trial import CONVENTIONS, SubjectSpec, role_list, simulate
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError

__all__ = [
    "ROUND2_CELLS",
    "SubjectSpec",
    "demo_extras",
    "demo_specs",
    "simulate",
    "write_demo_cohort",
    "write_subject_trial",
]


def demo_specs(n_subjects: int = 20, seed: int = 2023) -> list[SubjectSpec]:
    """The demo cohort's subject specifications (deterministic from ``seed``)."""
    if n_subjects < 1:
        raise InputError(f"n_subjects must be at least 1, got {n_subjects}")
    rng = np.random.default_rng(seed)
    formats = ("c3d", "trc", "csv")
    conventions = ("gait", "cross", "gait", "qualisys", "cross")
    specs = []
    for index in range(n_subjects):
        number = index + 1
        file_format = formats[index % 3]
        convention = "mapped" if number == 5 else conventions[index % len(conventions)]
        n_cycles = int(rng.integers(12, 16))
        planted = rng.choice(np.arange(3, n_cycles - 1), size=2, replace=False)
        specs.append(
            SubjectSpec(
                subject=f"S{number:02d}",
                file_format=file_format,
                convention=convention,
                prefix=f"Sub{number:02d}" if file_format == "c3d" and number % 2 == 1 else None,
                rate_hz=float(rng.choice([60.0, 100.0, 120.0])),
                leg_length_mm=float(np.round(rng.uniform(820.0, 1000.0), 1)),
                amplitude_x_mm=float(rng.uniform(55.0, 95.0)),
                amplitude_y_mm=float(rng.uniform(75.0, 120.0)),
                period_s=float(rng.uniform(3.0, 4.5)),
                n_cycles=n_cycles,
                standing_s=float(rng.uniform(2.5, 3.5)),
                vertical="y" if file_format == "trc" and number % 2 == 0 else "z",
                heading_rad=float(rng.uniform(-np.pi, np.pi)),
                jump_cycle=int(planted[0]),
                hurried_cycle=int(planted[1]) if number % 2 == 0 else None,
                long_gap_role=role_list(convention)[int(rng.integers(0, 4))],
                sheet_leg_length=number % 4 == 0,
                seed=int(rng.integers(0, 2**31 - 1)),
            )
        )
    return specs


def demo_extras(specs: list[SubjectSpec], seed: int = 2023) -> list[tuple[str, SubjectSpec, str]]:
    """The round-2 trials beside ``specs`` (docs: Method, "The demo cohort"): (file stem, spec,
    stem of the static trial that gives its subject frame or ""). The new subject is the next one
    the seed gives (S21 beside 20), in C3D."""
    number = len(specs) + 1
    new = replace(demo_specs(number, seed)[-1], file_format="c3d", prefix=f"Sub{number:02d}")
    base = {spec.subject: spec for spec in specs}
    static = {"static": True, "standing_s": 6.0, "jump_cycle": None, "hurried_cycle": None}
    moving = {"standing_s": 0.0, "lead_in_s": 0.0, "hurried_cycle": None}
    t2 = moving | {"jump_cycle": 5, "sway_mm": 12.0, "sway_hz": 0.06}
    post = {"heading_rad": 0.5, "hurried_cycle": None, "sway_mm": 15.0, "sway_hz": 0.04}
    new_trial = moving | {"sway_mm": 20.0, "sway_hz": 0.03, "sway_phase_rad": 2.0}
    plan = [  # file stem, subject, changes, the static trial giving the frame
        ("S02_static", base.get("S02"), static | {"sway_mm": 10.0, "sway_hz": 0.03}, ""),
        ("S02_t2", base.get("S02"), t2, "S02_static"),
        ("S03_post", base.get("S03"), post, ""),
        (f"{new.subject}_static", new, static | {"sway_mm": 10.0, "sway_hz": 0.02}, ""),
        (new.subject, new, new_trial, f"{new.subject}_static"),
    ]
    seeds = np.random.default_rng([seed, number]).integers(0, 2**31 - 1, size=len(plan))
    return [
        (stem, replace(spec, seed=int(trial_seed), **changes), frame_from)
        for (stem, spec, changes, frame_from), trial_seed in zip(plan, seeds, strict=True)
        if spec is not None
    ]


def write_subject_trial(out: Path, stem: str, spec: SubjectSpec, seed: int, **more) -> Path:
    """Simulate one trial; write its marker file and truth files (json, parquet) into ``out``."""
    trial = simulate(spec)
    raw = out / f"{stem}.{spec.file_format}"
    write_trial(raw, trial["time_s"], trial["labels"], trial["points_mm"], prefix=spec.prefix)
    truth = trial["truth"] | {"file": raw.name, "seed": seed} | more
    (out / f"{stem}.truth.json").write_text(
        pd.Series(truth).to_json(indent=2, force_ascii=False) + "\n", encoding="utf-8"
    )
    centre = dict(zip(("x_mm", "y_mm", "z_mm"), trial["centre_mm"].T, strict=True))
    truth_path = out / f"{stem}.truth.parquet"
    pd.DataFrame({"time_s": trial["time_s"]} | centre).to_parquet(truth_path, index=False)
    return raw


def _sheet_row(spec: SubjectSpec, raw: Path) -> dict:
    """A cohort sheet row of a demo trial."""
    mapped = ",".join(f"{r}={lab}" for r, lab in CONVENTIONS["mapped"].items())
    return {
        "subject": spec.subject,
        "raw": str(raw),
        "markers": mapped if spec.convention == "mapped" else "",
        "rate_hz": "",
        "leg_length_mm": f"{spec.leg_length_mm:.1f}" if spec.sheet_leg_length else "",
        "notes": f"SYNTHETIC demo volunteer ({spec.file_format}, {spec.convention} labels)",
    }


#: the columns of the round-2 sheet; its cells for today's rows (by subject) and extra trials
ROUND2_CELLS = {
    "S02": {"trial": "t1", "static": "S02_static"},
    "S02_t2": {"trial": "t2", "notes": "second trial, starts in motion"},
    "S03": {"session": "pre"},
    "S03_post": {"session": "post", "notes": "second session, with postural sway"},
    "S04": {"exclude_cycles": "3"},
}
_NEW_SUBJECT_NOTE = "new subject: static trial, twisting trial starts in motion, with sway"


def write_demo_cohort(
    out_dir: str | os.PathLike,
    n_subjects: int = 20,
    seed: int = 2023,
    amplitude_mm: tuple[float, float] | None = None,
    twist_hz: float | None = None,
) -> dict:
    """Write the demo cohort: marker files, truth files and ``subjects.tsv`` into ``out_dir``;
    and the round-2 trials (:func:`demo_extras`) with ``subjects_round2.tsv``.

    ``amplitude_mm`` (a'x, a'y) and ``twist_hz`` (revolutions per second) replace every
    volunteer's mean amplitudes and twisting speed, to make extreme trials (the per-cycle
    variation stays); None keeps the seed's."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    changes: dict = {}
    if amplitude_mm is not None:
        changes |= {
            "amplitude_x_mm": float(amplitude_mm[0]),
            "amplitude_y_mm": float(amplitude_mm[1]),
        }
    if twist_hz is not None:
        if not twist_hz > 0:
            raise InputError(
                f"--twist-hz must be a positive number of revolutions per second, got {twist_hz}"
            )
        changes["period_s"] = 1.0 / float(twist_hz)
    if amplitude_mm is not None and not min(amplitude_mm) > 0:
        raise InputError(f"--amplitude must be two positive numbers of mm, got {amplitude_mm}")
    specs = [replace(spec, **changes) for spec in demo_specs(n_subjects, seed)]
    rows = [_sheet_row(spec, write_subject_trial(out, spec.subject, spec, seed)) for spec in specs]
    sheet = out / "subjects.tsv"
    pd.DataFrame(rows).to_csv(sheet, sep="\t", index=False, lineterminator="\n")
    # round 2: today's rows, each subject's extra trials after its rows, the new subject last
    blank = dict.fromkeys(SHEET_COLUMNS, "")
    groups = {row["subject"]: [blank | row | ROUND2_CELLS.get(row["subject"], {})] for row in rows}
    files: dict[str, Path] = {}
    for stem, spec, frame_from in demo_extras(specs, seed):
        spec = replace(spec, **changes) if not spec.static else spec
        link = {"static_trial": files[frame_from].name} if frame_from else {}
        files[stem] = write_subject_trial(out, stem, spec, seed, trial_of=spec.subject, **link)
        if not spec.static:
            row = blank | _sheet_row(spec, files[stem]) | {"static": frame_from}
            cells = ROUND2_CELLS[stem] if stem != spec.subject else {"notes": _NEW_SUBJECT_NOTE}
            row |= cells | {"notes": f"{row['notes']}; {cells['notes']}"}
            groups.setdefault(spec.subject, []).append(row)
    table = pd.DataFrame([row for group in groups.values() for row in group])
    table["static"] = [str(files[stem]) if stem else "" for stem in table["static"]]
    sheet2 = out / "subjects_round2.tsv"
    table[list(SHEET_COLUMNS)].to_csv(sheet2, sep="\t", index=False, lineterminator="\n")
    return {
        "out": str(out),
        "subjects": len(rows),
        "sheet": str(sheet),
        "round2_sheet": str(sheet2),
        "text": f"wrote {len(rows)} SYNTHETIC demo volunteers and {sheet} to {out}; round 2: "
        f"{len(files)} more trials and {sheet2}",
    }
