"""The platform in a motion-capture trial: the lab frame registered to the robot frame by the frame
markers (:func:`register_lab`), and the platform pose per frame by its markers
(:func:`platform_poses`), both rigid least-squares fits (``scipy.spatial.transform.Rotation.
align_vectors``, the Kabsch solution, on centred points).

The trial's lab frame is arbitrary. The frame markers' positions are known in the robot frame
(``frame_markers_mm``), the platform markers' in the platform frame (``platform_markers_mm``, the
robot frame at home). Registration uses each frame marker's mean position over the trial; a
platform pose needs three or more of its markers in the frame. Marker labels match the robot
file's without regard to letter case. Pure functions of a
:class:`~waistmodel.ingest.capture.Capture`; nothing here knows files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from waistmodel.errors import InputError
from waistmodel.ingest.capture import Capture
from waistmodel.labels import shown_labels

__all__ = ["LabFrame", "PlatformPoses", "platform_poses", "register_lab"]

MAX_REGISTRATION_RMS_MM = 20.0
"""Frame markers fitting their robot-file positions worse than this (RMS) are another frame's,
or mislabelled: the trial cannot be registered."""


@dataclass(frozen=True)
class LabFrame:
    """The rigid transform robot = rotation · lab + translation_mm, the RMS residual of the frame
    markers' fit (mm) and the labels used."""

    rotation: np.ndarray
    translation_mm: np.ndarray
    rms_mm: float
    labels: tuple[str, ...]

    def to_robot(self, points_mm: np.ndarray) -> np.ndarray:
        """Lab points (..., 3) in the robot frame."""
        return points_mm @ self.rotation.T + self.translation_mm


@dataclass(frozen=True)
class PlatformPoses:
    """Per trial frame: time (s, the trial's clock from its first frame), pose (n, 3) x_mm, y_mm,
    yaw_rad in the robot frame (NaN where fewer than three platform markers are seen), and
    the markers' RMS fit residual (mm)."""

    t_s: np.ndarray
    pose: np.ndarray
    rms_mm: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.pose[:, 0])


def _rigid_fit(target: np.ndarray, source: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation R, translation t minimising |target − (R source + t)|² over points (k, 3)."""

    target_mean, source_mean = target.mean(axis=0), source.mean(axis=0)
    rotation, _ = Rotation.align_vectors(target - target_mean, source - source_mean)
    matrix = rotation.as_matrix()
    translation = target_mean - matrix @ source_mean
    residual = target - (source @ matrix.T + translation)
    return matrix, translation, float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))


def _columns(capture: Capture, markers: dict[str, np.ndarray], key: str) -> dict[str, int]:
    """{robot-file label: column of the capture} for the markers the capture has."""
    by_name = {label.casefold(): k for k, label in enumerate(capture.labels)}
    found = {label: by_name[label.casefold()] for label in markers if label.casefold() in by_name}
    if len(found) < 3:
        missing = [label for label in markers if label not in found]
        raise InputError(
            f"{capture.path}: {len(found)} of the robot file's {key} found (missing "
            f"{shown_labels(missing)}; the trial's labels: {shown_labels(capture.labels)}); "
            "a rigid fit needs three: label them as the robot file does"
        )
    return found


def register_lab(capture: Capture, frame_markers_mm: dict[str, np.ndarray]) -> LabFrame:
    """Register the trial's lab frame to the robot frame by the frame markers' mean positions."""
    if len(frame_markers_mm) < 3:
        raise InputError(
            "the robot file lists no frame_markers_mm (three or more, robot frame): a platform "
            "trial cannot be registered without them"
        )
    columns = _columns(capture, frame_markers_mm, "frame_markers_mm")
    labels, lab, robot = [], [], []
    for label, column in columns.items():
        points = capture.points_mm[:, column, :]
        seen = np.isfinite(points[:, 0])
        if seen.any():
            labels.append(label)
            lab.append(points[seen].mean(axis=0))
            robot.append(frame_markers_mm[label])
    if len(labels) < 3:
        raise InputError(
            f"{capture.path}: fewer than three frame markers are ever seen; the trial cannot "
            "be registered to the robot frame"
        )
    rotation, translation, rms = _rigid_fit(np.array(robot), np.array(lab))
    if rms > MAX_REGISTRATION_RMS_MM:
        raise InputError(
            f"{capture.path}: the frame markers {shown_labels(labels)} fit the robot file's "
            f"frame_markers_mm with an RMS residual of {rms:.1f} mm (at most "
            f"{MAX_REGISTRATION_RMS_MM:g}); wrong labels, moved markers or another robot"
        )
    return LabFrame(rotation, translation, rms, tuple(labels))


def platform_poses(
    capture: Capture, lab: LabFrame, platform_markers_mm: dict[str, np.ndarray]
) -> PlatformPoses:
    """The platform pose (x, y, yaw) in the robot frame in every frame of the trial."""
    if len(platform_markers_mm) < 3:
        raise InputError(
            "the robot file lists no platform_markers_mm (three or more, platform frame): the "
            "platform's pose cannot be measured without them"
        )
    columns = _columns(capture, platform_markers_mm, "platform_markers_mm")
    body = np.array([platform_markers_mm[label] for label in columns])
    seen_points = lab.to_robot(capture.points_mm[:, list(columns.values()), :])
    n = capture.n_frames
    pose = np.full((n, 3), np.nan)
    rms = np.full(n, np.nan)
    seen = np.isfinite(seen_points[..., 0])
    for frame in np.flatnonzero(seen.sum(axis=1) >= 3):
        mask = seen[frame]
        matrix, translation, rms[frame] = _rigid_fit(seen_points[frame, mask], body[mask])
        pose[frame] = translation[0], translation[1], np.arctan2(matrix[1, 0], matrix[0, 0])
    return PlatformPoses(capture.time_s - capture.time_s[0], pose, rms)
