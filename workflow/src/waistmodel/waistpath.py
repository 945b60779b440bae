"""The reference waist path (paper §3, Eqs. 3–5): a line, an ellipse, a line, on the leg sphere.

Horizontally the pelvis goes straight from A1 to A2 over [0, t1], once round the ellipse
X = a'x·cos(ω(t − t1)), Y = a'y·sin(ω(t − t1)) over (t1, t2] with ω = 2π/(t2 − t1), and straight
back from A6 = A2 to A7 = A1 over (t2, T]; T = t1 + t2 and k_t = 4·t1/t2. Z follows the sphere of
radius H about the ankles (Eq. 5): Z = sqrt(H² − X² − Y²) − H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from waistmodel.errors import InputError
from waistmodel.settings import check_param, check_setting

__all__ = ["FEATURE_NAMES", "ReferencePath", "feature_points", "time_split"]

FEATURE_NAMES = ("A1", "A2", "A3", "A4", "A5", "A6", "A7")


def feature_points(ax_mm: float, ay_mm: float, leg_length_mm: float) -> dict[str, np.ndarray]:
    """Feature points A1…A7 (mm, subject frame, relative to the standing pelvis centre).

    A1(0,0,0), A2(a'x,0,h1), A3(0,a'y,h2), A4(−a'x,0,h1), A5(0,−a'y,h2), A6 = A2, A7 = A1 with
    h1 = sqrt(H² − a'x²) − H and h2 = sqrt(H² − a'y²) − H.

    >>> p = feature_points(78.0, 102.5, 1100.0)
    >>> [round(float(v), 3) for v in p["A2"]]
    [78.0, 0.0, -2.769]
    """
    for name, value in (("ax_mm", ax_mm), ("ay_mm", ay_mm), ("leg_length_mm", leg_length_mm)):
        check_param(name, value, "mm", exclusiveMinimum=0)
    if max(ax_mm, ay_mm) >= leg_length_mm:
        raise InputError(
            f"amplitude {max(ax_mm, ay_mm):g} mm is not smaller than the leg length "
            f"{leg_length_mm:g} mm; check the leg length (mm) and the marker units"
        )
    h1 = np.sqrt(leg_length_mm**2 - ax_mm**2) - leg_length_mm
    h2 = np.sqrt(leg_length_mm**2 - ay_mm**2) - leg_length_mm
    a1 = np.zeros(3)
    a2 = np.array([ax_mm, 0.0, h1])
    return {
        "A1": a1,
        "A2": a2,
        "A3": np.array([0.0, ay_mm, h2]),
        "A4": np.array([-ax_mm, 0.0, h1]),
        "A5": np.array([0.0, -ay_mm, h2]),
        "A6": a2.copy(),
        "A7": a1.copy(),
    }


def time_split(duration_s: float, kt: float) -> tuple[float, float]:
    """Times t1 (end of the first line) and t2 (end of the ellipse) from T = t1 + t2, k_t = 4 t1/t2.

    Parameters
    ----------
    duration_s : float
        Total time T (s), positive.
    kt : float
        Time scale factor k_t = 4·t1/t2, in (0, 4) so that t1 < t2.

    Returns
    -------
    (t1_s, t2_s) : tuple of float

    >>> time_split(40.0, 1.0)
    (8.0, 32.0)
    """
    check_setting("plan", "duration_s", duration_s)
    check_setting("plan", "kt", kt)  # in (0, 4), so that the ellipse lasts t2 - t1 > 0
    t1_s = duration_s * kt / (kt + 4.0)
    return t1_s, duration_s - t1_s


@dataclass(frozen=True)
class ReferencePath:
    """The reference path of one subject, evaluable with its velocity and acceleration.

    Parameters
    ----------
    ax_mm, ay_mm : float
        Amplitudes a'x, a'y (mm).
    leg_length_mm : float
        Leg length H (mm), larger than both amplitudes.
    duration_s : float
        Total time T (s).
    kt : float
        Time scale factor k_t = 4·t1/t2, in (0, 4).

    >>> ref = ReferencePath(78.0, 102.5, 1100.0, 40.0, 1.0)
    >>> ref.via_times_s.tolist()
    [0.0, 8.0, 14.0, 20.0, 26.0, 32.0, 40.0]
    >>> bool(np.allclose(ref.evaluate(ref.via_times_s), ref.feature_points))
    True
    """

    ax_mm: float
    ay_mm: float
    leg_length_mm: float
    duration_s: float
    kt: float = 1.0

    def __post_init__(self) -> None:
        feature_points(self.ax_mm, self.ay_mm, self.leg_length_mm)  # checks the three lengths
        time_split(self.duration_s, self.kt)

    @property
    def t1_s(self) -> float:
        return time_split(self.duration_s, self.kt)[0]

    @property
    def t2_s(self) -> float:
        return time_split(self.duration_s, self.kt)[1]

    @property
    def omega_rad_s(self) -> float:
        """Angular rate of the ellipse, ω = 2π/(t2 − t1)."""
        return 2.0 * np.pi / (self.t2_s - self.t1_s)

    @property
    def via_times_s(self) -> np.ndarray:
        """Times of A1…A7: 0, t1, the ellipse's quarter points, t2, T."""
        t1, t2 = self.t1_s, self.t2_s
        quarter = (t2 - t1) / 4.0
        return np.array([0.0, t1, t1 + quarter, t1 + 2 * quarter, t1 + 3 * quarter, t2, t1 + t2])

    @property
    def feature_points(self) -> np.ndarray:
        """A1…A7 as a (7, 3) array (mm)."""
        points = feature_points(self.ax_mm, self.ay_mm, self.leg_length_mm)
        return np.array([points[name] for name in FEATURE_NAMES])

    def evaluate(self, t_s: np.ndarray | float, nu: int = 0, side: str = "right") -> np.ndarray:
        """Position (nu=0, mm), velocity (1, mm/s) or acceleration (2, mm/s²) at times ``t_s``.

        At t1 and t2 the path has a corner: ``side="left"`` takes the segment that ends there,
        ``side="right"`` the one that starts there. Returns an array of shape (len(t_s), 3).
        """
        if nu not in (0, 1, 2):
            raise InputError(f"nu must be 0, 1 or 2 (position, velocity, acceleration), got {nu}")
        if side not in ("left", "right"):
            raise InputError(f"side must be 'left' or 'right', got {side!r}")
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        total = self.duration_s
        if np.any(~np.isfinite(t)) or np.any(t < -1e-9 * total) or np.any(t > total * (1 + 1e-9)):
            raise InputError(f"t_s must lie within [0, {total:g}] s (the path's duration)")
        t1, t2 = self.t1_s, self.t2_s
        if side == "right":
            segment = np.where(t < t1, 0, np.where(t < t2, 1, 2))
        else:
            segment = np.where(t <= t1, 0, np.where(t <= t2, 1, 2))
        horizontal = np.zeros((3, t.size, 2))  # derivative order 0..2, time, (X, Y)
        line_out = segment == 0
        horizontal[0, line_out, 0] = self.ax_mm * t[line_out] / t1
        horizontal[1, line_out, 0] = self.ax_mm / t1
        back = segment == 2
        horizontal[0, back, 0] = self.ax_mm * (1.0 - (t[back] - t2) / t1)
        horizontal[1, back, 0] = -self.ax_mm / t1
        ring = segment == 1
        w = self.omega_rad_s
        theta = w * (t[ring] - t1)
        cos, sin = np.cos(theta), np.sin(theta)
        horizontal[0, ring] = np.column_stack([self.ax_mm * cos, self.ay_mm * sin])
        horizontal[1, ring] = np.column_stack([-self.ax_mm * w * sin, self.ay_mm * w * cos])
        horizontal[2, ring] = -(w**2) * horizontal[0, ring]
        return np.column_stack([horizontal[nu], _sphere_z(horizontal, self.leg_length_mm)[nu]])


def _sphere_z(horizontal: np.ndarray, leg_length_mm: float) -> np.ndarray:
    """Z and its first two time derivatives on the sphere Z = sqrt(H² − X² − Y²) − H."""
    pos, vel, acc = horizontal
    g = np.sum(pos**2, axis=1)
    g1 = 2.0 * np.sum(pos * vel, axis=1)
    g2 = 2.0 * np.sum(vel**2 + pos * acc, axis=1)
    root = np.sqrt(leg_length_mm**2 - g)
    return np.stack(
        [root - leg_length_mm, -g1 / (2 * root), -g2 / (2 * root) - g1**2 / (4 * root**3)]
    )
