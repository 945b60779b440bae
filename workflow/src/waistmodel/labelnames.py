"""Marker names: the roles' aliases, subject prefixes, unlabelled points and decorated labels.

The tables of :mod:`waistmodel.labels` (which finds the waist, leg and trunk markers of a file by
them): the roles of the three waist layouts, the aliases of each role (:data:`WAIST_ALIASES`,
:data:`LEG_ALIASES`, :data:`TRUNK_ALIASES`), a label's subject prefix (:func:`split_prefix`), the
points no software labelled (:func:`is_unlabelled`), and labels as other labs decorate them
(:func:`decorated_waist_roles`: OpenCap's ``r.ASIS_study``, ``LASI_1``, ``RASI-Marker``, ezc3d's
Vicon ``ASISl``), found by their side and landmark tokens, extra tokens ignored, ambiguity never
resolved by guessing.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Sequence

__all__ = [
    "CORNER_ROLES",
    "CROSS_ROLES",
    "LEG_ALIASES",
    "SACRAL_ROLES",
    "TRUNK_ALIASES",
    "WAIST_ALIASES",
    "decorated_matches",
    "decorated_waist_roles",
    "is_decorated_trunk",
    "is_unlabelled",
    "split_prefix",
]

CROSS_ROLES: tuple[str, ...] = ("front", "back", "left", "right")
CORNER_ROLES: tuple[str, ...] = ("front_left", "front_right", "back_left", "back_right")
SACRAL_ROLES: tuple[str, ...] = ("front_left", "front_right", "sacrum")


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
    # one marker on the sacrum (Plug-in Gait's SACR, the PSIS midpoint): Vicon's SACR and VSAC
    # (V.Sacral, a virtual sacral marker), S2 (the second sacral vertebra), pSacrum, SACRUM, and
    # the PSIS midpoint by name (MPSI, MPSIS, MidPSIS, PSISmid)
    "sacrum": frozenset(
        {"SACR", "SACRUM", "SACRAL", "VSAC", "VSACR", "VSACRAL", "S2", "PSACRUM"}
        | {"MPSI", "MPSIS", "MIDPSIS", "PSISMID", "MIDPSI"}
    ),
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

# trunk and head markers, which lie above the pelvis (Plug-in Gait's C7, T10, CLAV, STRN, the
# shoulders and the four head markers; Qualisys' names of the same; Cortex's R.Shoulder, ...)
TRUNK_ALIASES: frozenset[str] = frozenset(
    {"C7", "T10", "T8", "CLAV", "STRN", "LSHO", "RSHO", "LFHD", "RFHD", "LBHD", "RBHD", "HEAD"}
    | {"CV7", "TV10", "TV8", "SJN", "SXS", "LSAE", "RSAE", "LHEAD", "RHEAD", "HEADL", "HEADR"}
    | {"LSHOULDER", "RSHOULDER", "LCLAVICLE", "RCLAVICLE", "CLAVICLE", "STERNUM", "NECK"}
    | {"LACR", "RACR", "LACROMION", "RACROMION", "TOPHEAD", "HEADTOP", "FOREHEAD"}
)
_UNLABELLED = re.compile(r"^\*|^(unlabell?ed|unnamed|unknown)\b", re.IGNORECASE)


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


def is_unlabelled(label: str) -> bool:
    """True for points the capture software did not label (``*36``, ``Unlabeled 12``)."""
    return bool(_UNLABELLED.match(split_prefix(label)[1]))


# Decorated labels (``r.ASIS_study``, ``LASI_1``, ``RASI-Marker``, ``ASISl``): a label is cut
# into words at anything but a letter or a digit, and each word into tokens at case changes and
# digits (``r.ASIS_study`` -> R, ASIS, STUDY; ``LeftAsis`` -> LEFT, ASIS).
_WORDS = re.compile(r"[^0-9A-Za-z]+")
_TOKENS = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+")
_SIDE_TOKENS = {"left": frozenset({"L", "LEFT"}), "right": frozenset({"R", "RIGHT"})}
_LANDMARK_TOKENS = {
    "front": frozenset({"ASI", "ASIS", "IAS", "FWT"}),
    "back": frozenset({"PSI", "PSIS", "IPS", "BWT"}),
}
# written as one word with the side: the aliases, but not L/R + IAS/IPS (LIPS is a word; Qualisys
# writes L_IAS), and the landmark before its side (ezc3d's Vicon file: ASISl, PSISr)
_FUSED_CORNERS = {
    role: (WAIST_ALIASES[role] - {"LIAS", "RIAS", "LIPS", "RIPS"})
    | {
        mark + side
        for mark in _LANDMARK_TOKENS[role.split("_")[0]] - {"IAS", "IPS"}
        for side in _SIDE_TOKENS[role.split("_")[1]]
    }
    for role in CORNER_ROLES
}
# trunk names too common as words (a femoral head or neck) to be matched among other words
_TRUNK_WORDS = frozenset({"HEAD", "NECK", "STERNUM", "CLAVICLE", "FOREHEAD"})


def _words_and_tokens(label: str) -> tuple[set[str], list[str]]:
    """A label's words and tokens (upper case, prefix removed): (the words and the tokens as
    one set, the tokens in order)."""
    words = [w for w in _WORDS.split(split_prefix(label)[1]) if w]
    tokens = [t.upper() for word in words for t in _TOKENS.findall(word)]
    return {w.upper() for w in words} | set(tokens), tokens


def _pairs(tokens: list[str]) -> list[tuple[str, str]]:
    return list(itertools.pairwise(tokens))


def decorated_waist_roles(label: str) -> set[str]:
    """The waist roles a decorated label names: a side token and a landmark token next to each
    other in either order (``r.ASIS_study``, ``ASIS_L``), a word that is a waist marker's name
    (``LASI_1``, ``Sub:RPSI-Marker``, ``ASISl``), a sacral marker's name without a side token
    (``V.Sacral``, ``SACR_1``), or the cross layout's WAIST names (``Waist_Front``). Extra
    tokens are ignored; a label naming two roles names them both (and the caller uses neither).

    >>> sorted(decorated_waist_roles("r.ASIS_study")), sorted(decorated_waist_roles("PSISl"))
    (['front_right'], ['back_left'])
    >>> sorted(decorated_waist_roles("L_ASIS_to_R_ASIS")), decorated_waist_roles("Lips")
    (['front_left', 'front_right'], set())
    """
    if is_unlabelled(label):
        return set()
    singles, tokens = _words_and_tokens(label)
    pairs = _pairs(tokens)
    joined = singles | {a + b for a, b in pairs}
    roles = set()
    for role in CORNER_ROLES:
        end, side = role.split("_")
        marks, sides = _LANDMARK_TOKENS[end], _SIDE_TOKENS[side]
        if singles & _FUSED_CORNERS[role] or any(
            (a in sides and b in marks) or (a in marks and b in sides) for a, b in pairs
        ):
            roles.add(role)
    if joined & WAIST_ALIASES["sacrum"] and not set(tokens) & (
        _SIDE_TOKENS["left"] | _SIDE_TOKENS["right"]
    ):
        roles.add("sacrum")
    for role in CROSS_ROLES:
        if any("WAIST" in name for name in joined & WAIST_ALIASES[role]):
            roles.add(role)
    return roles


def decorated_matches(labels: Sequence[str], found: dict[str, list[str]]) -> dict[str, list[str]]:
    """``found`` with each waist role that no label names exactly given the decorated labels
    that name it and no other role."""
    named = {label: decorated_waist_roles(label) for label in labels}
    return {
        role: hits or [label for label, roles in named.items() if roles == {role}]
        for role, hits in found.items()
    }


def is_decorated_trunk(label: str) -> bool:
    """A trunk or head marker's name, whole or as a word among decorations (``C7_study``,
    ``r_shoulder_study``; not ``Femur_Head``)."""
    if is_unlabelled(label):
        return False
    singles, tokens = _words_and_tokens(label)
    joined = (singles - _TRUNK_WORDS) | {a + b for a, b in _pairs(tokens)}
    return bool(joined & TRUNK_ALIASES)
