"""Marker labels: subject prefixes, name aliases, and which labels play the waist and leg roles.

Three waist layouts are known. The paper's "cross" layout has one marker each at the front, back,
left and right of the waist; the standard gait set's "corners" layout has the four pelvis markers
LASI, RASI, LPSI and RPSI; the "sacral" layout (Plug-in Gait's three-marker pelvis) has LASI, RASI
and one sacral marker (SACR, VSAC, V.Sacral, S2, MPSI, ...), roles ``front_left``, ``front_right``
and ``sacrum``. This module is the one definition of the layouts: their roles
(:data:`WAIST_LAYOUTS`), which of them lie at the front and at the back and on the left and the
right of the pelvis (:data:`FRONT_ROLES`, :data:`BACK_ROLES`, :data:`LEFT_ROLES`,
:data:`RIGHT_ROLES`) and the layout of a set of roles (:func:`waist_layout`); it finds the waist,
leg, trunk and head markers of a file. The names it finds them by (the roles' aliases, subject
prefixes, unlabelled points, decorated labels) are :mod:`waistmodel.labelnames`.

Aliases are matched case-insensitively, ignoring spaces, ``_``, ``-`` and ``.`` (so ``L_IAS``,
``l asis`` and ``L.ASIS`` all match). A waist role that no label names so is looked for among
decorated labels (OpenCap's ``r.ASIS_study``, ``LASI_1``, ``RASI-Marker``, ezc3d's Vicon
``ASISl``) by their side and landmark tokens, extra tokens ignored; a label that names two roles,
or a role two such labels name, is not guessed.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence

from waistmodel.errors import InputError
from waistmodel.labelnames import (
    CORNER_ROLES,
    CROSS_ROLES,
    LEG_ALIASES,
    SACRAL_ROLES,
    TRUNK_ALIASES,
    WAIST_ALIASES,
    decorated_matches,
    decorated_waist_roles,
    is_decorated_trunk,
    is_unlabelled,
    split_prefix,
)

__all__ = [
    "BACK_ROLES",
    "CORNER_ROLES",
    "CROSS_ROLES",
    "FRONT_ROLES",
    "LEFT_ROLES",
    "LEG_ALIASES",
    "LEG_ROLES",
    "RIGHT_ROLES",
    "SACRAL_ROLES",
    "TRUNK_ALIASES",
    "WAIST_ALIASES",
    "WAIST_LAYOUTS",
    "decorated_waist_roles",
    "find_leg_roles",
    "find_trunk_markers",
    "find_waist_roles",
    "is_unlabelled",
    "normalise_label",
    "parse_marker_mapping",
    "shown_labels",
    "split_prefix",
    "strip_prefixes",
    "waist_layout",
]


def parse_marker_mapping(text: str) -> dict[str, str]:
    """``front=A,back=B,left=C,right=D`` -> ``{"front": "A", ...}`` (roles lower-cased).

    >>> parse_marker_mapping("Front=W1, back=W2")
    {'front': 'W1', 'back': 'W2'}
    """
    mapping: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        role, sep, label = part.partition("=")
        if not sep or not role.strip() or not label.strip():
            raise InputError(
                f"marker mapping item {part!r} is not ROLE=LABEL "
                "(e.g. front=LASI,back=LPSI,left=LTHI,right=RTHI)"
            )
        mapping[role.strip().lower()] = label.strip()
    return mapping


# in the order the layouts are preferred when several are complete: the paper's four markers,
# then the four corners (PSIS and a sacral marker both present: the four corners win)
WAIST_LAYOUTS: dict[str, tuple[str, ...]] = {
    "cross": CROSS_ROLES,
    "corners": CORNER_ROLES,
    "sacral": SACRAL_ROLES,
}
# per layout, the roles at the front and at the back of the pelvis (the subject's X axis points
# from the mean of the back ones to the mean of the front ones; the pelvis centre is the midpoint
# of those two means), and on its left and right
FRONT_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("front",),
    "corners": ("front_left", "front_right"),
    "sacral": ("front_left", "front_right"),
}
BACK_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("back",),
    "corners": ("back_left", "back_right"),
    "sacral": ("sacrum",),
}
LEFT_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("left",),
    "corners": ("front_left", "back_left"),
    "sacral": ("front_left",),
}
RIGHT_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("right",),
    "corners": ("front_right", "back_right"),
    "sacral": ("front_right",),
}

LEG_ROLES: tuple[str, ...] = (
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)


def waist_layout(roles: Iterable[str]) -> str:
    """The layout of waist roles (e.g. the keys of :func:`find_waist_roles`' answer).

    ``"sacral"`` when they hold the ``sacrum`` role, ``"corners"`` when they hold another
    corner role, else ``"cross"``.

    >>> waist_layout(["front_left", "front_right", "back_left", "back_right"])
    'corners'
    >>> waist_layout(["front_left", "front_right", "sacrum"])
    'sacral'
    >>> waist_layout({"front": "W1", "back": "W2", "left": "W3", "right": "W4"})
    'cross'
    """
    roles = set(roles)
    if "sacrum" in roles:
        return "sacral"
    return "corners" if roles & set(CORNER_ROLES) else "cross"


_SEPARATORS = re.compile(r"[\s_.\-]+")


def shown_labels(labels: Sequence[str]) -> str:
    """Labels joined for a one-line message; control characters in a label are escaped.

    Labels come from the file, so they are untrusted text: shown as they are when printable,
    with ``\\x1b``-style escapes otherwise (a newline or a terminal escape never reaches the
    message). ``(none)`` for no labels.

    >>> shown_labels(["LASI", "<b>", "bad\\nlabel"])
    'LASI, <b>, bad\\\\nlabel'
    """
    shown = [
        label if label.isprintable() else label.encode("unicode_escape").decode("ascii")
        for label in map(str, labels)
    ]
    return ", ".join(shown) or "(none)"


def strip_prefixes(labels: Sequence[str]) -> tuple[tuple[str, ...], str | None]:
    """Remove a subject prefix shared by the labels; return (labels, prefix).

    The labels are kept whole when they carry more than one distinct prefix (several subjects
    in one file) or when removing the prefix would make two labels equal (``Sub01:LASI`` beside
    ``LASI``), so that every label stays distinguishable.

    >>> strip_prefixes(["Sub07:LASI", "Sub07:RASI", "*3"])
    (('LASI', 'RASI', '*3'), 'Sub07')
    >>> strip_prefixes(["Sub07:LASI", "LASI"])
    (('Sub07:LASI', 'LASI'), None)
    """
    whole = tuple(str(label).strip() for label in labels)
    parts = [split_prefix(label) for label in labels]
    prefixes = {prefix for prefix, _ in parts if prefix is not None}
    stripped = tuple(name for _, name in parts)
    if len(prefixes) != 1 or len(set(stripped)) < len(set(whole)):
        return whole, None
    return stripped, prefixes.pop()


def normalise_label(label: str) -> str:
    """Upper-case a label, drop any subject prefix and the separators (space, ``_ - .``).

    >>> normalise_label("Sub01:l asis"), normalise_label("L_IAS"), normalise_label("L.ASIS")
    ('LASIS', 'LIAS', 'LASIS')
    """
    return _SEPARATORS.sub("", split_prefix(label)[1]).upper()


def _matches(labels: Sequence[str], aliases: Mapping[str, frozenset[str]]) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {role: [] for role in aliases}
    for label in labels:
        if is_unlabelled(label):
            continue
        key = normalise_label(label)
        for role, names in aliases.items():
            if key in names:
                found[role].append(label)
    return found


_SHOWN_ALIASES = {
    "front_left": "LASI/LASIS/L_IAS",
    "front_right": "RASI/RASIS/R_IAS",
    "back_left": "LPSI/LPSIS/L_IPS",
    "back_right": "RPSI/RPSIS/R_IPS",
    "sacrum": "SACR/VSAC/V.Sacral/S2",
    **{role: f"{role.upper()}/WAIST_{role.upper()}/WAIST{role[0].upper()}" for role in CROSS_ROLES},
}


def _resolve_label(wanted: str, labels: Sequence[str], source: str) -> str:
    """The label of ``labels`` an explicit mapping names: exact, prefix-free, or normalised."""
    if wanted in labels:
        return wanted
    bare = split_prefix(wanted)[1]
    for candidates in (
        [label for label in labels if split_prefix(label)[1] == bare],
        [label for label in labels if split_prefix(label)[1].lower() == bare.lower()],
        [label for label in labels if normalise_label(label) == normalise_label(bare)],
    ):
        if len(candidates) == 1:
            return candidates[0]
        if len(candidates) > 1:
            raise InputError(
                f"{source}: marker {wanted!r} of the mapping is ambiguous: it matches "
                f"{shown_labels(candidates)}; name one of them exactly"
            )
    raise InputError(
        f"{source}: marker {wanted!r} of the mapping is not in the file; its labels are: "
        f"{shown_labels(labels)}"
    )


def _mapping_layouts(mapping: Mapping[str, str], source: str) -> list[str]:
    """The layouts an explicit mapping's roles allow, in order of preference (all when it names
    none of the roles that tell the layouts apart)."""
    roles = set(mapping)
    unknown = sorted(roles - set(CROSS_ROLES) - set(CORNER_ROLES) - set(SACRAL_ROLES))
    if unknown:
        raise InputError(
            f"{source}: unknown waist role(s) {', '.join(unknown)} in the mapping; use "
            f"{','.join(CROSS_ROLES)} or {','.join(CORNER_ROLES)} or {','.join(SACRAL_ROLES)}"
        )
    cross = roles & set(CROSS_ROLES)
    pelvis = roles - cross
    if cross and pelvis:
        raise InputError(
            f"{source}: the mapping mixes the cross roles ({','.join(CROSS_ROLES)}) with the "
            f"pelvis roles ({', '.join(sorted(pelvis))}); give one layout"
        )
    if "sacrum" in roles and roles & {"back_left", "back_right"}:
        raise InputError(
            f"{source}: the mapping gives both a sacrum and back_left/back_right markers; give "
            f"the four corners ({','.join(CORNER_ROLES)}) or the three-marker pelvis "
            f"({','.join(SACRAL_ROLES)})"
        )
    if cross:
        return ["cross"]
    if "sacrum" in roles:
        return ["sacral"]
    if roles & {"back_left", "back_right"}:
        return ["corners"]
    return ["corners", "sacral"] if roles else list(WAIST_LAYOUTS)


def _incomplete(result: dict[str, str | None], layout: str, found: dict) -> str:
    """The problem of an incomplete layout, with the names each missing role is looked up by."""
    partial = ", ".join(f"{r}={label}" for r, label in result.items() if label is not None)
    if not partial:
        return (
            "no waist markers found (looked for LASI, RASI, LPSI, RPSI or SACR, or FRONT, BACK, "
            "LEFT, RIGHT and their aliases)"
        )
    missing = [role for role, label in result.items() if label is None]
    expected = ", ".join(f"{role} ({_SHOWN_ALIASES[role]})" for role in missing)
    if layout == "corners" and set(missing) == {"back_left", "back_right"} and not found["sacrum"]:
        expected += f", or one sacral marker: sacrum ({_SHOWN_ALIASES['sacrum']})"
    return f"waist markers incomplete: found {partial}; missing {expected}"


def find_waist_roles(
    labels: Sequence[str],
    mapping: Mapping[str, str] | None = None,
    *,
    source: str = "markers",
) -> dict[str, str]:
    """Decide which labels are the waist markers; return {role: label}.

    Parameters
    ----------
    labels
        Marker labels of the capture (unlabelled points such as ``*36`` never match).
    mapping
        Explicit {role: label}; its roles choose the layout (``front/back/left/right``,
        ``front_left/front_right/back_left/back_right`` or ``front_left/front_right/sacrum``)
        and win over aliases. Roles it leaves out are looked up by alias within the same layout.
    source
        Name of the file, used in error messages.

    Raises
    ------
    InputError
        When a mapped label is not in the file, two labels match one role, the same label is
        given two roles, or no complete layout is found.

    Notes
    -----
    When several layouts are complete the cross layout (the paper's four markers) wins, then the
    four corners: a file with LPSI, RPSI and a sacral marker uses the four corners.

    Examples
    --------
    >>> find_waist_roles(["Sub01:LASI", "R_IAS", "lpsi", "RPSIS", "*3"])
    {'front_left': 'Sub01:LASI', 'front_right': 'R_IAS', 'back_left': 'lpsi', 'back_right': 'RPSIS'}
    >>> find_waist_roles(["WaistFront", "WaistBack", "WaistLeft", "WaistRight"])["left"]
    'WaistLeft'
    >>> find_waist_roles(["LASI", "RASI", "V.Sacral", "LKNE"])
    {'front_left': 'LASI', 'front_right': 'RASI', 'sacrum': 'V.Sacral'}
    """
    labels = [str(label) for label in labels]
    mapping = {str(k).strip().lower(): str(v).strip() for k, v in (mapping or {}).items()}
    allowed = _mapping_layouts(mapping, source)
    chosen = {role: _resolve_label(label, labels, source) for role, label in mapping.items()}
    found = decorated_matches(labels, _matches(labels, WAIST_ALIASES))
    complete = [
        name
        for name in allowed
        if all(role in chosen or found[role] for role in WAIST_LAYOUTS[name])
    ]
    if complete:
        layout = complete[0]
    else:  # the layout closest to complete (the first of a tie), for the message
        layout = max(
            allowed, key=lambda n: sum(r in chosen or bool(found[r]) for r in WAIST_LAYOUTS[n])
        )
    roles = WAIST_LAYOUTS[layout]
    for role in roles:
        hits = found[role]
        if role not in chosen and len(hits) > 1:
            raise InputError(
                f"{source}: labels {' and '.join(repr(h) for h in hits)} all match the waist "
                f"role {role}; keep one, or map it explicitly with --markers {role}=LABEL"
            )
    result = {role: chosen.get(role) or (found[role][0] if found[role] else None) for role in roles}
    if any(label is None for label in result.values()):
        raise InputError(
            f"{source}: {_incomplete(result, layout, found)}; labels in the file: "
            f"{shown_labels(labels)}; map them with --markers front=..,back=..,left=..,right=.. "
            "(or front_left=..,front_right=..,back_left=..,back_right=.., or "
            "front_left=..,front_right=..,sacrum=..) or the sheet's markers column"
        )
    used: dict[str, str] = {}
    for role, label in result.items():
        if label in used:
            sacral = (
                "; a single sacral marker plays the role sacrum (--markers "
                "front_left=..,front_right=..,sacrum=LABEL)"
                if layout == "corners"
                else ""
            )
            raise InputError(
                f"{source}: label {label!r} is given two waist roles ({used[label]} and {role}); "
                f"each role needs its own marker{sacral}"
            )
        used[label] = role
    return {role: str(label) for role, label in result.items()}


def find_trunk_markers(labels: Sequence[str]) -> list[str]:
    """The trunk and head markers (C7, T10, CLAV, STRN, shoulders, head) among the labels.

    >>> find_trunk_markers(["LASI", "Sub01:C7", "clav", "LFHD", "*4"])
    ['Sub01:C7', 'clav', 'LFHD']
    """
    return [
        str(label)
        for label in labels
        if not is_unlabelled(str(label))
        and (normalise_label(str(label)) in TRUNK_ALIASES or is_decorated_trunk(str(label)))
    ]


def find_leg_roles(labels: Sequence[str]) -> dict[str, str]:
    """The hip, knee and ankle markers found by alias; {role: label}, only the roles found.

    A role matched by two labels is left out rather than guessed (the leg length then comes from
    the cohort sheet).

    >>> find_leg_roles(["LGTR", "R_FTC", "LKNE", "RLMAL", "LTOE"])
    {'left_hip': 'LGTR', 'right_hip': 'R_FTC', 'left_knee': 'LKNE', 'right_ankle': 'RLMAL'}
    """
    found = _matches([str(label) for label in labels], LEG_ALIASES)
    return {role: hits[0] for role, hits in found.items() if len(hits) == 1}
