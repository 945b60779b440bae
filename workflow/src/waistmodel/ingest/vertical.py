"""The lab's vertical, decided from the data (docs: Method, "The vertical"): :func:`decide_up`.

Capture systems write Z-up (Vicon, Qualisys, Cortex C3D) or Y-up (OpenSim TRC, many Cortex and
Motive exports) files, and nothing in a TRC or CSV says which. The rule, on the frames where every
waist marker is seen:

1. **Anatomy gives the axis and the sign.** Each of these directions, when its mean lies within
   36.9° (cosine 0.8) of a lab axis, says that axis and its sign:

   - the pelvis markers' plane: its upward normal ``(front - back) x (left - right)`` (X anterior
     x Y left = Z up, in a right-handed lab), from the labelled markers alone (the pelvis tilts
     10-20°);
   - the leg markers: from the ankles or knees up to the pelvis centre (at least 200 mm);
   - the trunk and head markers (C7, T10, CLAV, STRN, shoulders, head): from the pelvis centre
     up to them (at least 100 mm).
2. **The least motion of the pelvis centre** gives an axis (no sign): while twisting, the centre
   moves tens of mm in the horizontal plane and a few mm vertically, so the lab axis along which
   its standard deviation is at most half the next smallest one (itself at least 5 mm) is the
   vertical. It is a witness only for motion like twisting (flat: the least spread at most a
   quarter of the middle one; spread over a plane: the largest at most three times the middle
   one; in place: no axis ranging over more than 1000 mm) or when no anatomical direction speaks:
   walking moves the pelvis least sideways, not vertically.
3. **The pelvis height** gives the sign along the axis found when the file has neither leg nor
   trunk markers (500-1500 mm above a lab origin on the floor, or as far below it).

Every piece of evidence that speaks must agree (one axis, one sign), and at least two must speak
for the answer (the plane alone, say, is not enough); a disagreement, no axis, no sign or a single
witness ends in one line asking for ``--up`` (a sheet's ``up`` column). A C3D's own hint
(``POINT:Y_SCREEN``, the axis shown upwards) is a witness only when it agrees and decides the axis
only when the data decide none; when the data decide otherwise it is reported (screen settings are
often left at their defaults). Pure computation.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture
from waistmodel.labels import (
    BACK_ROLES,
    FRONT_ROLES,
    LEFT_ROLES,
    RIGHT_ROLES,
    find_trunk_markers,
    split_prefix,
    waist_layout,
)

__all__ = ["UP_CHOICES", "Vertical", "decide_up", "parse_up", "up_label"]

UP_CHOICES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
#: an anatomical direction (the pelvis markers' normal, legs to pelvis, pelvis to trunk) speaks
#: when its cosine to a lab axis is at least this (36.9°)
PLANE_MIN_COSINE = 0.8
#: least motion: the smallest spread is at most this fraction of the next, itself >= MIN_MOTION_MM
MOTION_RATIO = 0.5
MIN_MOTION_MM = 5.0
#: least motion is a witness only for motion like twisting: flat (the least SD at most this
#: fraction of the middle one: a few mm against tens), spread over a plane (the largest SD at
#: most TWIST_SPREAD_RATIO times the middle one) and in place (no axis ranging over more than
#: IN_PLACE_RANGE_MM)
TWIST_FLATNESS = 0.25
TWIST_SPREAD_RATIO = 3.0
IN_PLACE_RANGE_MM = 1000.0
#: anatomical evidence: legs this far below the pelvis centre, trunk this far above (along the
#: axis they name); the pelvis height range (the sign without leg or trunk markers)
LEGS_BELOW_MM = 200.0
TRUNK_ABOVE_MM = 100.0
PELVIS_HEIGHT_MM = (500.0, 1500.0)
_AXIS = re.compile(r"^\s*([+-]?)\s*([xyz])\s*$", re.IGNORECASE)
_ASK = "give the lab's up axis with --up (+z, +y, -y, +x, ...) or the sheet's up column"


@dataclass(frozen=True)
class Vertical:
    """The lab vertical: ``up`` a unit vector along a lab axis, ``lab`` its name (``"+y"``),
    ``source`` how it was found (``"--up"``, ``"pelvis markers' plane; least pelvis motion; leg
    markers below"``, ``"C3D POINT:Y_SCREEN"``)."""

    up: np.ndarray
    lab: str
    source: str


def parse_up(text: str, what: str = "--up") -> str:
    """A given up axis as ``"+z"``-style text; refused unless it names a lab axis.

    >>> parse_up("Z"), parse_up(" -y "), parse_up("+X")
    ('+z', '-y', '+x')
    """
    match = _AXIS.match(str(text))
    if not match:
        raise InputError(
            f"{what} {str(text)[:40]!r} is not a lab axis; give one of {', '.join(UP_CHOICES)}"
        )
    return f"{match.group(1) or '+'}{match.group(2).lower()}"


def up_label(up: np.ndarray) -> str:
    """``"+z"``-style name of a unit vector along a lab axis.

    >>> up_label(np.array([0.0, -1.0, 0.0]))
    '-y'
    """
    axis = int(np.argmax(np.abs(up)))
    return f"{'+' if up[axis] > 0 else '-'}{'xyz'[axis]}"


def _vector(label: str) -> np.ndarray:
    up = np.zeros(3)
    up["xyz".index(label[1])] = 1.0 if label[0] == "+" else -1.0
    return up


def _mean_of(waist: list[np.ndarray], roles: list[str], wanted: tuple[str, ...]) -> np.ndarray:
    """The mean of the ``wanted`` waist markers (``waist``: one (n, 3) array per role): summed
    in turn and divided, as ``mean(axis=1)`` of them stacked does, without stacking them."""
    total = waist[roles.index(wanted[0])].copy()
    for role in wanted[1:]:
        total += waist[roles.index(role)]
    total /= len(wanted)
    return total


def _plane(waist: list[np.ndarray], roles: list[str]) -> tuple[str | None, str]:
    """The pelvis markers' upward normal: (axis label or None, what it says)."""
    layout = waist_layout(roles)
    forward = _mean_of(waist, roles, FRONT_ROLES[layout])
    forward -= _mean_of(waist, roles, BACK_ROLES[layout])
    left = _mean_of(waist, roles, LEFT_ROLES[layout])
    left -= _mean_of(waist, roles, RIGHT_ROLES[layout])
    normal = np.cross(forward, left)
    del forward, left
    length = np.linalg.norm(normal, axis=1)
    ok = length > 0
    if not ok.any():
        return None, "the pelvis markers span no plane"
    if ok.all():  # the unit normals in place (no copy of them)
        normal /= length[:, None]
        mean = normal.mean(axis=0)
    else:
        mean = (normal[ok] / length[ok, None]).mean(axis=0)
    size = float(np.linalg.norm(mean))
    if not size > 0:
        return None, "the pelvis markers' plane has no mean direction"
    mean /= size
    axis = int(np.argmax(np.abs(mean)))
    angle = float(np.degrees(np.arccos(min(1.0, abs(mean[axis])))))
    label = f"{'+' if mean[axis] > 0 else '-'}{'xyz'[axis]}"
    if not abs(mean[axis]) >= PLANE_MIN_COSINE:
        return None, f"the pelvis markers' plane is tilted {angle:.0f}° from every lab axis"
    return label, f"the pelvis markers' plane says {label} ({angle:.0f}° off)"


def _points(capture, labels: list[str], seen: np.ndarray) -> np.ndarray | None:
    """Mean over the given markers (frames of ``seen``; NaN where all of them are missing)."""
    if not labels:
        return None
    index = {label: i for i, label in enumerate(capture.labels)}
    every = bool(seen.all())
    total = count = np.zeros(0)
    for k, label in enumerate(labels):  # marker by marker (summed in order): no copy of them all
        marker = capture.points_mm[:, index[label]]
        marker = marker if every else marker[seen]
        finite = np.isfinite(marker).all(axis=1)
        part = np.where(finite[:, None], marker, 0.0)
        if k == 0:
            total, count = part, finite.astype(np.intp)
        else:
            total += part
            count += finite
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count[:, None] > 0, total / count[:, None], np.nan)


@dataclass(frozen=True)
class _Evidence:
    """What one piece of evidence says: ``label`` (``"+z"``, or None when it gives only an axis
    or nothing), ``axis`` (0-2, or None when it does not speak), the phrase for messages and the
    short form for the source (empty for one that is not counted)."""

    label: str | None
    axis: int | None
    says: str
    short: str


def _plane_evidence(waist: list[np.ndarray], roles: list[str]) -> _Evidence:
    label, says = _plane(waist, roles)
    axis = None if label is None else "xyz".index(label[1])
    return _Evidence(label, axis, says, "pelvis markers' plane")


def _spread(centre: np.ndarray) -> np.ndarray:
    return np.nanstd(centre, axis=0)


def _least_motion(centre: np.ndarray) -> tuple[int | None, str]:
    """The lab axis along which the pelvis centre moves least, when it is clearly least."""
    spread = _spread(centre)
    order = np.argsort(spread)
    low, next_low = float(spread[order[0]]), float(spread[order[1]])
    shown = "/".join(f"{v:.1f}" for v in spread)
    if next_low >= MIN_MOTION_MM and low <= MOTION_RATIO * next_low:
        axis = int(order[0])
        return axis, f"the pelvis centre moves least along {'xyz'[axis]} (SD x/y/z {shown} mm)"
    return None, f"no axis of clearly least pelvis motion (SD x/y/z {shown} mm)"


def _twisting_like(centre: np.ndarray) -> bool:
    """True when the pelvis centre moves like twisting: flat, spread over a plane and in place
    (False for walking, whose motion runs along one line or bobs as much as it sways, and for
    NaN spreads)."""
    spread = np.sort(_spread(centre))
    ranges = np.nanmax(centre, axis=0) - np.nanmin(centre, axis=0)
    flat = bool(spread[0] <= TWIST_FLATNESS * spread[1])
    planar = bool(spread[2] <= TWIST_SPREAD_RATIO * spread[1])
    return flat and planar and bool(np.all(ranges <= IN_PLACE_RANGE_MM))


def _direction(offset: np.ndarray, least_mm: float) -> tuple[str | None, str]:
    """A direction measured per frame (n, 3): its median, as (axis label or None, what it says)
    — a label when it is at least ``least_mm`` long and within 36.9° of a lab axis."""
    offset = offset[np.isfinite(offset).all(axis=1)]
    if not offset.size:
        return None, "never seen with the pelvis"
    median = np.median(offset, axis=0)
    length = float(np.linalg.norm(median))
    if not length >= least_mm:
        return None, f"only {length:.0f} mm from the pelvis centre"
    axis = int(np.argmax(np.abs(median)))
    cosine = abs(float(median[axis])) / length
    angle = float(np.degrees(np.arccos(min(1.0, cosine))))
    label = f"{'+' if median[axis] > 0 else '-'}{'xyz'[axis]}"
    if not cosine >= PLANE_MIN_COSINE:
        return None, f"{angle:.0f}° from every lab axis"
    return label, f"{label} ({angle:.0f}° off)"


def _same_subject(labels: list[str], waist_labels) -> list[str]:
    """The labels of the waist markers' subject: those under the waist markers' prefix when the
    waist markers share one (a file of two subjects, one of them mapped), else all."""
    prefixes = {split_prefix(label)[0] for label in waist_labels}
    if len(prefixes) != 1 or None in prefixes:
        return labels
    return [label for label in labels if split_prefix(label)[0] in prefixes]


def _anatomy(
    capture, waist_labels, leg_roles: dict, centre: np.ndarray, seen: np.ndarray
) -> list[_Evidence]:
    """The directions of the leg markers (up to the pelvis) and of the trunk and head markers
    (up from it, those of the waist markers' subject), for the groups the file has."""
    legs = [leg_roles[r] for r in leg_roles if r.endswith(("_ankle", "_knee"))]
    trunk = _same_subject(find_trunk_markers(capture.labels), waist_labels)
    found = []
    for markers, what, above, least in (
        (legs, "leg markers", False, LEGS_BELOW_MM),
        (trunk, "trunk/head markers", True, TRUNK_ABOVE_MM),
    ):
        mean = _points(capture, markers, seen)
        if mean is None:
            continue
        label, said = _direction(mean - centre if above else centre - mean, least)
        where = "above" if above else "below"
        shown = ", ".join(markers[:4]) + (", ..." if len(markers) > 4 else "")
        says = (
            f"the {what} ({shown}) lie {where}: {said}"
            if label
            else f"the {what} ({shown}): {said}"
        )
        axis = None if label is None else "xyz".index(label[1])
        found.append(_Evidence(label, axis, says, f"{what} {where}"))
    return found


def _height(centre: np.ndarray, axis: int) -> _Evidence | None:
    """The sign along ``axis`` that the pelvis height gives (a lab origin on the floor)."""
    height = float(np.median(centre[:, axis]))
    low, high = PELVIS_HEIGHT_MM
    if not low <= abs(height) <= high:
        return None
    label = f"{'+' if height > 0 else '-'}{'xyz'[axis]}"
    return _Evidence(
        label, axis, f"the pelvis height is {height:.0f} mm", f"pelvis height {height:.0f} mm"
    )


def _hint(capture) -> str | None:
    hint = getattr(capture, "up_hint", None)
    if not hint:
        return None
    try:
        return parse_up(hint)
    except InputError:
        return None


def _ask(name, says: list[str]) -> InputError:
    return InputError(f"{name}: cannot tell which lab axis is up ({'; '.join(says)}); {_ASK}")


def _centre(waist: list[np.ndarray], roles: list[str]) -> np.ndarray:
    """The pelvis centre: the markers' mean, or the midpoint of midASIS and the sacrum."""
    if waist_layout(roles) == "sacral":
        return (_mean_of(waist, roles, FRONT_ROLES["sacral"]) + waist[roles.index("sacrum")]) / 2
    return _mean_of(waist, roles, tuple(roles))


def _witnesses(capture, waist_roles, leg_roles, waist, seen) -> tuple[list[_Evidence], list[str]]:
    """Every piece of evidence that speaks (anatomy with axis and sign, least motion with an
    axis, the pelvis height with a sign), in the order the source names them, and what each piece
    of evidence says (for a message)."""
    roles = list(waist_roles)
    centre = _centre(waist, roles)
    plane = _plane_evidence(waist, roles)
    anatomy = _anatomy(capture, waist_roles.values(), leg_roles, centre, seen)
    motion, motion_says = _least_motion(centre)
    speaking = [e for e in (plane, *anatomy) if e.label is not None]
    if motion is not None and speaking and not _twisting_like(centre):
        motion_says += ", not twisting in place: not counted"
        motion = None
    says = [plane.says, motion_says, *(e.says for e in anatomy)]
    witnesses = [] if plane.label is None else [plane]
    if motion is not None:
        witnesses.append(_Evidence(None, motion, motion_says, "least pelvis motion"))
    witnesses += [e for e in anatomy if e.label is not None]
    axes = {e.axis for e in witnesses}
    if not anatomy and len(axes) == 1:
        height = _height(centre, axes.pop())
        if height is not None:
            witnesses.append(height)
            says.append(height.says)
    return witnesses, says


def decide_up(
    capture: Capture,
    waist_roles: dict[str, str],
    leg_roles: dict[str, str],
    given: str | None = None,
) -> Vertical:
    """The lab vertical of a capture, by the rule of this module (or ``given``, e.g. ``"+y"``).

    Raises
    ------
    InputError
        One line naming the file and what each piece of evidence says, asking for ``--up``, when
        the data do not decide or disagree.
    """
    if given is not None:
        label = parse_up(given)
        return Vertical(_vector(label), label, "--up")
    name, roles = capture.path, list(waist_roles)
    index = {label: i for i, label in enumerate(capture.labels)}
    # one (n, 3) array per waist marker: views of the capture's (copies of the frames seen
    # when a marker is missing somewhere), never a stack of them all
    waist = [capture.points_mm[:, index[waist_roles[r]]].astype(float, copy=False) for r in roles]
    seen = np.isfinite(waist[0]).all(axis=1)
    for marker in waist[1:]:
        seen &= np.isfinite(marker).all(axis=1)
    if seen.sum() < 2:
        raise _ask(name, ["fewer than 2 frames with every waist marker"])
    waist = waist if seen.all() else [marker[seen] for marker in waist]
    witnesses, says = _witnesses(capture, waist_roles, leg_roles, waist, seen)
    hint = _hint(capture)
    axes = {e.axis for e in witnesses}
    signs = {e.label for e in witnesses if e.label is not None}
    if len(axes) > 1 or len(signs) > 1:
        raise _ask(name, says)
    if not axes and hint is None:
        raise _ask(name, says)
    axis = axes.pop() if axes else "xyz".index(hint[1])
    if signs:
        label = signs.pop()
    elif hint is not None and "xyz".index(hint[1]) == axis:
        label = hint
    else:
        raise _ask(name, [*says, f"no marker tells the sign of {'xyz'[axis]}"])
    used = [e.short for e in witnesses]
    if hint == label:
        used.append("C3D POINT:Y_SCREEN")
    if len(used) < 2:  # one piece of evidence alone (e.g. a degenerate marker plane) is no answer
        raise _ask(name, [*says, "nothing confirms it"])
    source = "; ".join(used)
    if hint is not None and hint != label:
        source += f" (the file's POINT:Y_SCREEN says {hint}: the data win)"
    return Vertical(_vector(label), label, source)
