"""Whether the trials of one model unit can be one person (rows of one subject and session).

Ingest records per trial what a person does not change between the trials of a session
(:func:`waistmodel.ingest.body.body_measures`: measured leg length, pelvis width, the distances
between the four waist markers) and the subject name the capture software prefixes to the labels.
Trials that disagree beyond the config's limits are refused: pooling two people would average two
waist models into one that fits neither (docs: Method, "Trials of one unit are one person"). Pure.
"""

from __future__ import annotations

import itertools

__all__ = ["one_person_problem"]


def _pair_problems(a: dict, b: dict, settings: dict) -> list[str]:
    """What two trials' records (pelvis.parquet metadata) disagree on, in words."""
    found = []
    if a.get("prefix") and b.get("prefix") and a["prefix"] != b["prefix"]:
        found.append(
            f"the capture names subject {a['prefix']!r} in one and {b['prefix']!r} in the other"
        )
    body_a, body_b = a.get("body") or {}, b.get("body") or {}
    if not (body_a and body_b):
        return found  # results of an older ingest: nothing measured to compare
    if body_a.get("layout") != body_b.get("layout"):
        found.append(
            f"different waist marker sets ({body_a.get('layout')} vs {body_b.get('layout')} layout)"
        )
        return found
    limits = (
        ("leg_length_mm", "leg length (hip-ankle markers)", "max_leg_length_change_mm"),
        ("pelvis_width_mm", "pelvis width", "max_pelvis_width_change_mm"),
    )
    for key, what, limit in limits:
        x, y = body_a.get(key), body_b.get(key)
        if x is not None and y is not None and abs(x - y) > settings[limit]:
            found.append(
                f"{what} {x:.1f} vs {y:.1f} mm ({abs(x - y):.1f} mm apart, more than "
                f"{limit} = {settings[limit]:g})"
            )
    cluster_a, cluster_b = body_a.get("cluster_mm") or {}, body_b.get("cluster_mm") or {}
    changes = {
        pair: abs(cluster_a[pair] - cluster_b[pair])
        for pair in cluster_a
        if cluster_a.get(pair) is not None and cluster_b.get(pair) is not None
    }
    if changes:
        pair = max(changes, key=changes.get)
        if changes[pair] > settings["max_cluster_change_mm"]:
            found.append(
                f"waist markers {pair.replace('-', ' to ')} {cluster_a[pair]:.1f} vs "
                f"{cluster_b[pair]:.1f} mm ({changes[pair]:.1f} mm apart, more than "
                f"max_cluster_change_mm = {settings['max_cluster_change_mm']:g})"
            )
    return found


def one_person_problem(trials: list[tuple[str, dict]], settings: dict) -> str | None:
    """The first pair of trials that cannot be one person, in one line, or None.

    ``trials``: (label, pelvis.parquet metadata) per trial of the unit, in sheet order;
    ``settings``: the model settings (the ``max_*_change_mm`` limits). A person's leg length and
    pelvis width (bone) do not change between the trials of a session, and markers that stay on
    keep their distances; marker placement and skin movement move them by a few millimetres,
    which the defaults leave room for.

    >>> body = {"layout": "corners", "leg_length_mm": 820.9, "pelvis_width_mm": 240.0}
    >>> one = {"source": {"path": "a.c3d"}, "body": body}
    >>> two = {"source": {"path": "b.c3d"}, "body": body | {"leg_length_mm": 982.8}}
    >>> limits = {"max_leg_length_change_mm": 20, "max_pelvis_width_change_mm": 15,
    ...           "max_cluster_change_mm": 20}
    >>> one_person_problem([("1", one), ("2", two)], limits)[:60]
    'trials 1 (a.c3d) and 2 (b.c3d) cannot be one person: leg len'
    """
    for (label_a, a), (label_b, b) in itertools.combinations(trials, 2):
        found = _pair_problems(a, b, settings)
        if found:
            name_a = (a.get("source") or {}).get("path")
            name_b = (b.get("source") or {}).get("path")
            return (
                f"trials {label_a} ({name_a}) and {label_b} ({name_b}) cannot be one person: "
                + "; ".join(found)
                + "; the sheet's rows of one subject and session are one person's trials: give "
                "each person their own subject ID (or raise the limit if the markers were moved)"
            )
    return None
