"""Marker labels: subject prefixes, name aliases, and which labels play the waist and leg roles.

Two waist layouts are known. The paper's "cross" layout has one marker each at the front, back,
left and right of the waist; the standard gait set's "corners" layout has the four pelvis markers
LASI, RASI, LPSI and RPSI. This module is the one definition of both layouts: their roles
(:data:`WAIST_LAYOUTS`), which of them lie at the front and at the back of the pelvis
(:data:`FRONT_ROLES`, :data:`BACK_ROLES`) and the layout of a set of roles (:func:`waist_layout`).

Aliases are matched case-insensitively, ignoring spaces, ``_``, ``-`` and ``.`` (so ``L_IAS``,
``l asis`` and ``L.ASIS`` all match).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence

from waistmodel.errors import InputError

__all__ = [
    "BACK_ROLES",
    "CORNER_ROLES",
    "CROSS_ROLES",
    "FRONT_ROLES",
    "LEG_ALIASES",
    "LEG_ROLES",
    "WAIST_ALIASES",
    "WAIST_LAYOUTS",
    "find_leg_roles",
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


CROSS_ROLES: tuple[str, ...] = ("front", "back", "left", "right")
CORNER_ROLES: tuple[str, ...] = ("front_left", "front_right", "back_left", "back_right")
WAIST_LAYOUTS: dict[str, tuple[str, ...]] = {"cross": CROSS_ROLES, "corners": CORNER_ROLES}
# per layout, the roles at the front and at the back of the pelvis (the subject's X axis points
# from the mean of the back ones to the mean of the front ones)
FRONT_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("front",),
    "corners": ("front_left", "front_right"),
}
BACK_ROLES: dict[str, tuple[str, ...]] = {
    "cross": ("back",),
    "corners": ("back_left", "back_right"),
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

    ``"corners"`` when they hold a corner role, else ``"cross"``.

    >>> waist_layout(["front_left", "front_right", "back_left", "back_right"])
    'corners'
    >>> waist_layout({"front": "W1", "back": "W2", "left": "W3", "right": "W4"})
    'cross'
    """
    return "corners" if set(roles) & set(CORNER_ROLES) else "cross"


def _cross(word: str, letter: str) -> frozenset[str]:
    return frozenset({word, f"WAIST{word}", f"{word}WAIST", f"WAIST{letter}"})


# Normalised aliases (upper case, separators removed) of each role.
WAIST_ALIASES: dict[str, frozenset[str]] = {
    "front": _cross("FRONT", "F"),
    "back": _cross("BACK", "B"),
    "left": _cross("LEFT", "L"),
    "right": _cross("RIGHT", "R"),
    # LFWT/RFWT/LBWT/RBWT: front and back waist markers of Vicon's older marker sets (the CMU
    # motion-capture database), placed over the same four pelvis landmarks
    "front_left": frozenset({"LASI", "LASIS", "LIAS", "LFWT"}),
    "front_right": frozenset({"RASI", "RASIS", "RIAS", "RFWT"}),
    "back_left": frozenset({"LPSI", "LPSIS", "LIPS", "LBWT"}),
    "back_right": frozenset({"RPSI", "RPSIS", "RIPS", "RBWT"}),
}


def _sided(side: str, names: Iterable[str]) -> frozenset[str]:
    return frozenset(side + name for name in names)


_HIP = ("GTR", "GT", "TROC", "HIP", "FTC")
_KNEE = ("KNE", "KNEE", "FLE")
_ANKLE = ("ANK", "ANKLE", "LMAL", "FAL")
LEG_ALIASES: dict[str, frozenset[str]] = {
    "left_hip": _sided("L", _HIP),
    "right_hip": _sided("R", _HIP),
    "left_knee": _sided("L", _KNEE),
    "right_knee": _sided("R", _KNEE),
    "left_ankle": _sided("L", _ANKLE),
    "right_ankle": _sided("R", _ANKLE),
}

_SEPARATORS = re.compile(r"[\s_.\-]+")
_UNLABELLED = re.compile(r"^\*|^(unlabell?ed|unnamed|unknown)\b", re.IGNORECASE)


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


def split_prefix(label: str) -> tuple[str | None, str]:
    """Split ``"Sub07:LASI"`` into ``("Sub07", "LASI")``; a label without a prefix gives None.

    >>> split_prefix("Sub07:LASI")
    ('Sub07', 'LASI')
    >>> split_prefix("LASI")
    (None, 'LASI')
    """
    prefix, sep, name = str(label).rpartition(":")
    if not sep or not prefix.strip() or not name.strip():
        return None, str(label).strip()
    return prefix.strip(), name.strip()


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


def is_unlabelled(label: str) -> bool:
    """True for points the capture software did not label (``*36``, ``Unlabeled 12``)."""
    return bool(_UNLABELLED.match(split_prefix(label)[1]))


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


def find_waist_roles(
    labels: Sequence[str],
    mapping: Mapping[str, str] | None = None,
    *,
    source: str = "markers",
) -> dict[str, str]:
    """Decide which labels are the four waist markers; return {role: label}.

    Parameters
    ----------
    labels
        Marker labels of the capture (unlabelled points such as ``*36`` never match).
    mapping
        Explicit {role: label}; its roles choose the layout (``front/back/left/right`` or
        ``front_left/front_right/back_left/back_right``) and win over aliases. Roles it leaves
        out are looked up by alias within the same layout.
    source
        Name of the file, used in error messages.

    Raises
    ------
    InputError
        When a mapped label is not in the file, two labels match one role, the same label is
        given two roles, or no complete layout is found.

    Examples
    --------
    >>> find_waist_roles(["Sub01:LASI", "R_IAS", "lpsi", "RPSIS", "*3"])
    {'front_left': 'Sub01:LASI', 'front_right': 'R_IAS', 'back_left': 'lpsi', 'back_right': 'RPSIS'}
    >>> find_waist_roles(["WaistFront", "WaistBack", "WaistLeft", "WaistRight"])["left"]
    'WaistLeft'
    """
    labels = [str(label) for label in labels]
    mapping = {str(k).strip().lower(): str(v).strip() for k, v in (mapping or {}).items()}
    unknown = sorted(set(mapping) - set(CROSS_ROLES) - set(CORNER_ROLES))
    if unknown:
        raise InputError(
            f"{source}: unknown waist role(s) {', '.join(unknown)} in the mapping; use "
            f"{','.join(CROSS_ROLES)} or {','.join(CORNER_ROLES)}"
        )
    layouts = [name for name, roles in WAIST_LAYOUTS.items() if set(mapping) & set(roles)]
    if len(layouts) > 1:
        raise InputError(
            f"{source}: the mapping mixes the cross roles ({','.join(CROSS_ROLES)}) with the "
            f"corner roles ({','.join(CORNER_ROLES)}); give one layout"
        )
    chosen = {role: _resolve_label(label, labels, source) for role, label in mapping.items()}
    found = _matches(labels, WAIST_ALIASES)
    complete = [
        name
        for name, roles in WAIST_LAYOUTS.items()
        if all(role in chosen or found[role] for role in roles)
    ]
    if layouts:
        layout = layouts[0]
    elif complete:
        layout = complete[0]  # "cross" first: the paper's four waist markers win
    else:
        layout = max(WAIST_LAYOUTS, key=lambda n: sum(bool(found[r]) for r in WAIST_LAYOUTS[n]))
    roles = WAIST_LAYOUTS[layout]
    for role in roles:
        hits = found[role]
        if role not in chosen and len(hits) > 1:
            raise InputError(
                f"{source}: labels {' and '.join(repr(h) for h in hits)} all match the waist "
                f"role {role}; keep one, or map it explicitly with --markers {role}=LABEL"
            )
    result = {role: chosen.get(role) or (found[role][0] if found[role] else None) for role in roles}
    missing = [role for role, label in result.items() if label is None]
    if missing:
        partial = ", ".join(f"{r}={label}" for r, label in result.items() if label is not None)
        if partial:
            expected = ", ".join(f"{role} ({_SHOWN_ALIASES[role]})" for role in missing)
            problem = f"waist markers incomplete: found {partial}; missing {expected}"
        else:
            problem = (
                "no waist markers found (looked for LASI, RASI, LPSI, RPSI or FRONT, BACK, "
                "LEFT, RIGHT and their aliases)"
            )
        raise InputError(
            f"{source}: {problem}; labels in the file: {shown_labels(labels)}; map "
            "them with --markers front=..,back=..,left=..,right=.. (or front_left=..,"
            "front_right=..,back_left=..,back_right=..) or the sheet's markers column"
        )
    used: dict[str, str] = {}
    for role, label in result.items():
        if label in used:
            raise InputError(
                f"{source}: label {label!r} is given two waist roles ({used[label]} and {role}); "
                "each role needs its own marker"
            )
        used[label] = role
    return {role: str(label) for role, label in result.items()}


def find_leg_roles(labels: Sequence[str]) -> dict[str, str]:
    """The hip, knee and ankle markers found by alias; {role: label}, only the roles found.

    A role matched by two labels is left out rather than guessed (the leg length then comes from
    the cohort sheet).

    >>> find_leg_roles(["LGTR", "R_FTC", "LKNE", "RLMAL", "LTOE"])
    {'left_hip': 'LGTR', 'right_hip': 'R_FTC', 'left_knee': 'LKNE', 'right_ankle': 'RLMAL'}
    """
    found = _matches([str(label) for label in labels], LEG_ALIASES)
    return {role: hits[0] for role, hits in found.items() if len(hits) == 1}
