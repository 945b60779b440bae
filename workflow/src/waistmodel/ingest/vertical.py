"""The lab's vertical, decided from the data (docs: Method, "The vertical"): :func:`decide_up`.

Capture systems write Z-up (Vicon, Qualisys, Cortex C3D) or Y-up (OpenSim TRC, many Cortex and
Motive exports) files, and nothing in a TRC or CSV says which. The rule, on the frames where every
waist marker is seen:

1. **The pelvis markers' plane.** The waist markers lie about a horizontal plane (the pelvis tilts
   10-20°). Its upward normal is ``(front - back) x (left - right)`` (X anterior x Y left = Z up,
   in a right-handed lab), from the labelled markers alone. It decides the axis and the sign when
   its mean direction lies within 36.9° (cosine 0.8) of a lab axis.
2. **The least motion of the pelvis centre.** While twisting, the centre moves tens of mm in the
   horizontal plane and a few mm vertically: the lab axis along which its standard deviation is
   at most half the next smallest one (itself at least 5 mm) is the vertical axis.
3. **The sign, cross-checked** along that axis by the leg markers (ankles or knees at least
   200 mm below the pelvis centre), else by the trunk and head markers (C7, T10, CLAV, STRN,
   shoulders, head: at least 100 mm above it), else by the pelvis height (500-1500 mm above a
   lab origin on the floor, or as far below it).

Every piece of evidence that speaks must agree, and at least two must speak for the answer (the
plane alone, say, is not enough); a disagreement, no axis, no sign or a single witness ends in one
line asking for ``--up`` (a sheet's ``up`` column). A C3D's own hint (``POINT:Y_SCREEN``, the axis
shown upwards) is used only when the data decide neither axis nor sign; when the data decide, it is
reported if it disagrees (screen settings are often left at their defaults). Pure computation.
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
    waist_layout,
)

__all__ = ["UP_CHOICES", "Vertical", "decide_up", "parse_up", "up_label"]

UP_CHOICES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
#: the pelvis markers' normal decides when its cosine to a lab axis is at least this (36.9°)
PLANE_MIN_COSINE = 0.8
#: least motion: the smallest spread is at most this fraction of the next, itself >= MIN_MOTION_MM
MOTION_RATIO = 0.5
MIN_MOTION_MM = 5.0
#: sign evidence: legs this far below the pelvis centre, trunk this far above, pelvis height range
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


def _least_motion(centre: np.ndarray) -> tuple[int | None, str]:
    """The lab axis along which the pelvis centre moves least, when it is clearly least."""
    spread = np.std(centre, axis=0)
    order = np.argsort(spread)
    low, next_low = float(spread[order[0]]), float(spread[order[1]])
    shown = "/".join(f"{v:.1f}" for v in spread)
    if next_low >= MIN_MOTION_MM and low <= MOTION_RATIO * next_low:
        axis = int(order[0])
        return axis, f"the pelvis centre moves least along {'xyz'[axis]} (SD x/y/z {shown} mm)"
    return None, f"no axis of clearly least pelvis motion (SD x/y/z {shown} mm)"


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


def _sign_evidence(capture, leg_roles: dict, centre: np.ndarray, seen: np.ndarray, axis: int):
    """Signs of the vertical along ``axis`` that the other markers give: [(sign, what they say,
    the short form for the source)]."""
    legs = [leg_roles[r] for r in leg_roles if r.endswith(("_ankle", "_knee"))]
    trunk = find_trunk_markers(capture.labels)
    found = []
    for markers, what, above, least in (
        (legs, "leg markers", False, LEGS_BELOW_MM),
        (trunk, "trunk/head markers", True, TRUNK_ABOVE_MM),
    ):
        mean = _points(capture, markers, seen)
        if mean is None:
            continue
        offset = (mean - centre)[:, axis] if above else (centre - mean)[:, axis]
        offset = offset[np.isfinite(offset)]
        if offset.size and abs(float(np.median(offset))) >= least:
            sign = 1 if np.median(offset) > 0 else -1
            where = "above" if above else "below"
            shown = ", ".join(markers[:4]) + (", ..." if len(markers) > 4 else "")
            found.append((sign, f"the {what} ({shown}) lie {where}", f"{what} {where}"))
    if not legs and not trunk:
        height = float(np.median(centre[:, axis]))
        low, high = PELVIS_HEIGHT_MM
        if low <= abs(height) <= high:
            said = f"the pelvis height is {height:.0f} mm"
            found.append((1 if height > 0 else -1, said, f"pelvis height {height:.0f} mm"))
    return found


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
    if waist_layout(roles) == "sacral":  # the midpoint of midASIS and the sacrum
        centre = (_mean_of(waist, roles, FRONT_ROLES["sacral"]) + waist[roles.index("sacrum")]) / 2
    else:
        centre = _mean_of(waist, roles, tuple(roles))
    plane, plane_says = _plane(waist, roles)
    motion, motion_says = _least_motion(centre)
    hint = _hint(capture)
    says = [plane_says, motion_says]
    if plane is not None and motion is not None and "xyz".index(plane[1]) != motion:
        raise _ask(name, says)
    if plane is None and motion is None and hint is None:
        raise _ask(name, says)
    axis = "xyz".index(plane[1]) if plane is not None else motion
    axis = "xyz".index(hint[1]) if axis is None else axis
    signs = [(1 if plane[0] == "+" else -1, plane_says, "")] if plane is not None else []
    signs += _sign_evidence(capture, leg_roles, centre, seen, axis)
    said = [what for _, what, _ in signs] or [f"no marker tells the sign of {'xyz'[axis]}"]
    if len({sign for sign, _, _ in signs}) > 1:
        raise _ask(name, [motion_says, *said] if plane is None else said)
    used = [("pelvis markers' plane" if plane is not None else None)]
    used.append("least pelvis motion" if motion is not None else None)
    if signs:
        label = f"{'+' if signs[0][0] > 0 else '-'}{'xyz'[axis]}"
        used += [short for _, _, short in signs if short]
    elif hint is not None and "xyz".index(hint[1]) == axis:
        label = hint
    else:
        raise _ask(name, [motion_says, *said])
    if hint == label:
        used.append("C3D POINT:Y_SCREEN")
    used = [u for u in used if u]
    if len(used) < 2:  # one piece of evidence alone (e.g. a degenerate marker plane) is no answer
        raise _ask(name, [*dict.fromkeys([plane_says, motion_says, *said]), "nothing confirms it"])
    source = "; ".join(used)
    if hint is not None and hint != label:
        source += f" (the file's POINT:Y_SCREEN says {hint}: the data win)"
    return Vertical(_vector(label), label, source)
