"""The four-cable robot's record (:class:`Robot`): plain data, read from its file by
:mod:`waistmodel.cables.robotfile`; the kinematics and tensions are functions of it
(:mod:`waistmodel.cables.kinematics`, :mod:`waistmodel.cables.tensions`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Robot"]


@dataclass(frozen=True, eq=False)
class Robot:
    """Geometry, drive train and limits of the four-cable robot (read from ``robot.yaml``).

    Attributes are in mm, s, rad, N and kg; ``wrench_box`` is (3, 2): rows Fx (N), Fy (N) and
    Mz (N·mm, converted from the file's N·m), columns min and max. ``pulley_radius_mm`` 0 is the
    point model (cables leave at a_i); ``pulley_entry_rad`` (4,) and ``pulley_sense`` (4,), +1
    for ccw and −1 for cw, describe the guide pulleys when it is positive.
    ``cable_axial_stiffness_N`` None is a rigid cable; ``min_cable_clearance_mm`` None reports
    the clearance without enforcing it. ``platform_markers_mm`` (platform frame) and
    ``frame_markers_mm`` (robot frame) map motion-capture marker labels to (3,) positions; empty
    when the file lists none.
    """

    source: str
    geometry_status: str
    frame_points_mm: np.ndarray
    platform_points_mm: np.ndarray
    platform_mass_kg: float
    patient_mass_kg: float
    wrench_box: np.ndarray
    tension_min_N: float
    tension_max_N: float
    drum_radius_mm: float
    groove_pitch_mm: float
    gear_ratio: float
    encoder_counts_per_rev: int
    cable_length_min_mm: float
    cable_length_max_mm: float
    max_cable_speed_mm_s: float
    max_cable_accel_mm_s2: float
    control_rate_hz: float
    pulley_radius_mm: float = 0.0
    pulley_entry_rad: np.ndarray = field(default_factory=lambda: np.zeros(4))
    pulley_sense: np.ndarray = field(default_factory=lambda: np.ones(4))
    cable_axial_stiffness_N: float | None = None
    cable_diameter_mm: float | None = None
    min_cable_clearance_mm: float | None = None
    platform_markers_mm: dict[str, np.ndarray] = field(default_factory=dict)
    frame_markers_mm: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def moving_mass_kg(self) -> float:
        """Mass the cables accelerate: platform plus the whole patient (conservative)."""
        return self.platform_mass_kg + self.patient_mass_kg

    @property
    def wrench_corners(self) -> np.ndarray:
        """The 8 corners (8, 3) of the external wrench box (N, N, N·mm)."""
        return np.array(list(itertools.product(*self.wrench_box)), dtype=float)
