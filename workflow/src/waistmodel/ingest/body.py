"""What a trial says about the person in it: leg length, pelvis width and the waist-marker cluster.

Trials that the cohort sheet pools into one model unit are trials of one person in one session.
Ingest measures, per trial, what does not change for a person within a session, and records it in
``pelvis.parquet`` (metadata ``body``); the model stage compares the trials of a unit
(:mod:`waistmodel.model.identity`). Pure: arrays in, a dict out.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence

import numpy as np

from waistmodel.labels import (
    LEG_ALIASES,
    is_unlabelled,
    normalise_label,
    shown_labels,
    waist_layout,
)

__all__ = ["body_measures", "leg_marker_problems", "repeated_labels"]

# the left-right pair whose distance is the pelvis width, per waist layout: the inter-ASIS breadth
# for the corners (gait) layout, the left-right marker distance for the cross layout
_WIDTH = {
    "corners": ("front_left", "front_right"),
    "sacral": ("front_left", "front_right"),
    "cross": ("left", "right"),
}


def _leg_length(points_mm: np.ndarray, index: dict[str, int], leg_roles: dict[str, str]):
    """Median over frames of the hip-ankle distance, left and right averaged; None without
    those markers."""
    sides = []
    for side in ("left", "right"):
        hip, ankle = leg_roles.get(f"{side}_hip"), leg_roles.get(f"{side}_ankle")
        if hip is None or ankle is None:
            continue
        distance = np.linalg.norm(points_mm[:, index[hip]] - points_mm[:, index[ankle]], axis=1)
        if np.isfinite(distance).any():
            sides.append(float(np.nanmedian(distance)))
    return float(np.mean(sides)) if sides else None


def body_measures(
    waist_mm: np.ndarray,
    waist_roles: dict[str, str],
    points_mm: np.ndarray,
    labels: list[str],
    leg_roles: dict[str, str],
) -> dict:
    """The trial's own measures of the person (whatever the sheet or a static trial gives).

    Parameters
    ----------
    waist_mm : (n, 4, 3)
        The four waist markers (filled, low-passed), in the order of ``waist_roles``.
    waist_roles : dict
        Role -> label of the four waist markers.
    points_mm, labels : (n, m, 3), list
        Every marker of the capture, for the hip and ankle markers of ``leg_roles``.

    Returns
    -------
    dict
        ``layout`` (``cross`` or ``corners``), ``pelvis_width_mm`` (median over frames of the
        left-right pair's distance), ``cluster_mm`` (median over frames of each of the six
        distances between two waist markers, keyed by the two roles in alphabetical order,
        ``front_left-front_right``) and ``leg_length_mm`` (median
        hip-ankle distance, left and right averaged; None without those markers). Medians over
        every frame with the markers seen, so that twisting and standing trials compare.
    """
    roles = list(waist_roles)
    cluster = {}
    for (i, a), (j, b) in itertools.combinations(enumerate(roles), 2):
        distance = np.linalg.norm(waist_mm[:, i] - waist_mm[:, j], axis=1)
        cluster["-".join(sorted((a, b)))] = (
            float(np.nanmedian(distance)) if np.isfinite(distance).any() else None
        )
    layout = waist_layout(roles)
    width = "-".join(sorted(_WIDTH[layout]))
    index = {label: k for k, label in enumerate(labels)}
    return {
        "layout": layout,
        "pelvis_width_mm": cluster.get(width),
        "cluster_mm": cluster,
        "leg_length_mm": _leg_length(points_mm, index, leg_roles),
    }


def repeated_labels(labels: Sequence[str]) -> dict[str, int]:
    """Labels given more than once in a capture, with how many times (file order).

    >>> repeated_labels(["LKNE", "RKNE", "LKNE", "*1", "*1"])
    {'LKNE': 2}
    """
    counts = Counter(str(label) for label in labels if not is_unlabelled(str(label)))
    return {label: n for label, n in counts.items() if n > 1}


def leg_marker_problems(labels: Sequence[str]) -> list[str]:
    """Why hip, knee or ankle roles were not found (one phrase per problem; [] when all were).

    A role matched by two labels is left out rather than guessed: a label given twice (two
    subjects in one file, or a marker labelled twice) or two aliases of one role. A role no
    label matches is listed with the names looked for.

    >>> leg_marker_problems(["LKNE", "LKNE", "RKNE", "LANK", "RANK", "LGTR", "RGTR"])
    ["left_knee: 'LKNE' is given 2 times in the file (left out rather than guessed)"]
    >>> leg_marker_problems(["LKNE", "RKNE", "LANK", "RANK"])
    ['no label for left_hip (LFTC/LGT/LGTR/LHIP/LTROC), right_hip (RFTC/RGT/RGTR/RHIP/RTROC)']
    """
    names = [str(label) for label in labels]
    problems, missing = [], []
    for role, aliases in LEG_ALIASES.items():
        hits = [
            name for name in names if not is_unlabelled(name) and normalise_label(name) in aliases
        ]
        if not hits:
            missing.append(f"{role} ({'/'.join(sorted(aliases))})")
        elif len(set(hits)) == 1 and len(hits) > 1:
            problems.append(
                f"{role}: {shown_labels(hits[:1])!r} is given {len(hits)} times in the file "
                "(left out rather than guessed)"
            )
        elif len(hits) > 1:
            problems.append(
                f"{role}: labels {shown_labels(sorted(set(hits)))} all match it (left out rather "
                "than guessed)"
            )
    if missing:
        problems.append(f"no label for {', '.join(missing)}")
    return problems
