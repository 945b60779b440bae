"""Tension distribution of the four-cable robot (docs: Robot).

Pott's improved closed-form method: the tensions are the solution of ``A f = w`` (A the structure
matrix of :mod:`waistmodel.cables.kinematics`) closest in the 2-norm to the mid tension
``f_m = (f_min + f_max)/2``: ``f = f_m + A⁺ (w − A f_m)``. f is as smooth as the pose. The robust
check: for every corner w_c of the external wrench box, ``f_c = f_m + A⁺ (w_c − A f_m)`` must lie
within the bounds; a sample where one does not is infeasible (never another method in its place).
Vectorised over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from waistmodel.cables.kinematics import (
    N_CABLES,
    Vector,
    as_array,
    home_lengths,
    paid_out_lengths,
    sample_blocks,
    stacked,
    structure_matrix,
)
from waistmodel.cables.robot import Robot

__all__ = ["TensionDistribution", "distribute_tensions", "home_paid_out", "home_tensions"]

NULL_EPS = 1e-12  # |h_i| below this (h of unit norm): cable i takes no part in the pretension


@dataclass(frozen=True, eq=False)
class TensionDistribution:
    """Tensions ``f = f_m + A⁺ (w − A f_m)`` along a trajectory (all arrays have n rows).

    Attributes
    ----------
    tensions_N : (n, 4)
        Nominal tensions (for the nominal wrench).
    null_space : (n, 4)
        h: unit null-space vector of A, signed so that its components sum to ≥ 0 (f − f_m is
        orthogonal to it; a geometry is tensionable where all its components share one sign).
    corner_tensions_N : (n, 4, k)
        Tensions for every wrench offset k (the corners of the external wrench box).
    worst_min_N, worst_max_N : (n, 4)
        Lowest and highest tension of each cable over the wrench offsets.
    bounds_N : (f_min, f_max)
    feasible : (n,) bool
        Every corner's tensions within bounds and A of full rank.
    singular : (n,) bool
        A has rank < 3 (the cables cannot hold the platform in every direction).
    """

    tensions_N: np.ndarray
    null_space: np.ndarray
    corner_tensions_N: np.ndarray
    worst_min_N: np.ndarray
    worst_max_N: np.ndarray
    bounds_N: tuple[float, float]
    feasible: np.ndarray
    singular: np.ndarray

    def margins_N(self, sample: int) -> np.ndarray:
        """``min(f_c − f_min, f_max − f_c)`` (4, k) at one sample: negative where corner k's
        tension of a cable leaves its bounds."""
        corners = self.corner_tensions_N[sample]
        return np.minimum(corners - self.bounds_N[0], self.bounds_N[1] - corners)


def distribute_tensions(
    structure: np.ndarray,
    wrench: np.ndarray,
    tension_range_N: tuple[float, float],
    wrench_offsets: np.ndarray | None = None,
) -> TensionDistribution:
    """Planar tension distribution of a 4-cable, 3-DOF platform (one redundant cable).

    ``f = f_m + A⁺ (w − A f_m)``: of all solutions of ``A f = w`` the one closest to the mid
    tension f_m (Pott's improved closed-form method), so f − f_m lies in the row space of A and f
    is a smooth function of A and w. For every wrench ``w + offset_k`` the same formula gives
    ``f_k = f + A⁺ offset_k``; the sample is feasible when every f_k lies within the bounds.

    Parameters
    ----------
    structure : array (n, 3, 4)
        Structure matrices (:func:`structure_matrix`).
    wrench : array (n, 3)
        Nominal wrench the cables must supply (Fx N, Fy N, Mz N·mm).
    tension_range_N : (min, max)
    wrench_offsets : array (k, 3), optional
        Offsets added to the nominal wrench for the worst case (default: none). Tensions are affine
        in the wrench, so the corners of a box are enough.

    Examples
    --------
    >>> a = np.array([[[-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-1.0, 1.0, -1.0, 1.0]]])
    >>> dist = distribute_tensions(a, np.zeros((1, 3)), (20.0, 600.0))
    >>> dist.tensions_N.round(6)
    array([[310., 310., 310., 310.]])
    """
    structure = np.asarray(structure, dtype=float)
    if structure.ndim != 3 or structure.shape[1:] != (3, N_CABLES):
        raise ValueError(f"structure must have shape (n, 3, 4), got {structure.shape}")
    n = structure.shape[0]
    wrench = as_array(wrench, "wrench", 3)
    if wrench.shape[0] != n:
        raise ValueError(f"wrench must have {n} rows like structure, got {wrench.shape[0]}")
    f_min, f_max = (float(v) for v in tension_range_N)
    if not 0 <= f_min < f_max:
        raise ValueError(
            f"tension_range_N must be (min, max) with 0 <= min < max, got {f_min, f_max}"
        )
    offsets = np.zeros((1, 3)) if wrench_offsets is None else as_array(wrench_offsets, "offsets", 3)

    structure = np.ascontiguousarray(structure)
    wrench = tuple(wrench.T)
    return concatenate_blocks(
        [
            distribute_rows(structure[b], tuple(w[b] for w in wrench), (f_min, f_max), offsets)
            for b in sample_blocks(n)
        ]
    )


def _closest_to_mid(
    structure: np.ndarray, wrench: Vector, mid: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The nominal tensions ``f = f_m + A⁺ (w − A f_m)`` (n, 4), A⁺ (n, 4, 3), the null space
    (n, 4) and the singular samples (n,), one sample independent of the others; the structure
    matrices (n, 3, 4), the wrench (Fx, Fy, Mz) as components, each (n,) or a scalar."""
    n = structure.shape[0]
    # null space: the generalised cross product of A's rows, h_j = (−1)^j det(A without column
    # j); by Cauchy–Binet |h|² = det(A Aᵀ), so a tiny |h| also marks a rank-deficient A
    minors = np.stack(
        [(-1) ** j * np.linalg.det(np.delete(structure, j, axis=2)) for j in range(N_CABLES)],
        axis=1,
    )
    norm_sq = np.einsum("nj,nj->n", minors, minors)
    gram = np.einsum("nik,njk->nij", structure, structure)  # A Aᵀ
    singular = norm_sq <= 1e-12 * np.prod(np.diagonal(gram, axis1=1, axis2=2), axis=1)
    gram[singular] = np.eye(3)
    h = (
        np.where(singular[:, None], 0.0, minors)
        / np.sqrt(np.where(singular, 1.0, norm_sq))[:, None]
    )
    null_space = h * np.where(h.sum(axis=1) < 0, -1.0, 1.0)[:, None]
    pinv = structure.transpose(0, 2, 1) @ np.linalg.inv(gram)  # A⁺ = Aᵀ (A Aᵀ)⁻¹
    rhs = np.broadcast_to(stacked(wrench).T, (n, 3)) - mid * structure.sum(axis=2)
    nominal = mid + np.einsum("nkj,nj->nk", pinv, rhs)
    return nominal, pinv, null_space, singular


def distribute_rows(
    structure: np.ndarray,
    wrench: Vector,
    bounds: tuple[float, float],
    offsets: np.ndarray,
    out: np.ndarray | None = None,
) -> TensionDistribution:
    """:func:`distribute_tensions` of checked inputs, ``structure`` (n, 3, 4) and the wrench as
    components (:func:`_closest_to_mid`); ``out``: where to put the tensions
    at the offsets, (k, n, 4) (a block of a whole schedule's, see :func:`concatenate_blocks`)."""
    f_min, f_max = bounds
    nominal, pinv, null_space, singular = _closest_to_mid(structure, wrench, 0.5 * (f_min + f_max))
    # f for each wrench offset, f_k = f + A⁺ offset_k, laid out (k,n,4) for fast reductions
    # over k; one BLAS product
    by_offset = np.add(np.tensordot(offsets, pinv, axes=([1], [2])), nominal, out=out)
    worst_min, worst_max = by_offset.min(axis=0), by_offset.max(axis=0)
    corners = by_offset.transpose(1, 2, 0)  # (n,4,k), a view
    lowest = np.minimum(
        np.minimum(worst_min[:, 0], worst_min[:, 1]), np.minimum(worst_min[:, 2], worst_min[:, 3])
    )
    highest = np.maximum(
        np.maximum(worst_max[:, 0], worst_max[:, 1]), np.maximum(worst_max[:, 2], worst_max[:, 3])
    )
    feasible = (lowest >= f_min) & (highest <= f_max) & ~singular
    return TensionDistribution(
        tensions_N=nominal,
        null_space=null_space,
        corner_tensions_N=corners,
        worst_min_N=worst_min,
        worst_max_N=worst_max,
        bounds_N=(f_min, f_max),
        feasible=feasible,
        singular=singular,
    )


def concatenate_blocks(
    parts: list[TensionDistribution], by_offset: np.ndarray | None = None
) -> TensionDistribution:
    """The distributions of consecutive blocks of samples as one; ``by_offset``: the (k, n, 4)
    array their tensions at the offsets were put in (``out`` of :func:`distribute_rows`), if any."""
    if len(parts) == 1 and by_offset is None:
        return parts[0]
    fields = ("tensions_N", "null_space", "worst_min_N", "worst_max_N")
    joined = {key: np.concatenate([getattr(p, key) for p in parts]) for key in fields}
    if by_offset is None:  # the corners are views (n,4,k) of arrays (k,n,4): joined as those
        by_offset = np.concatenate([p.corner_tensions_N.transpose(2, 0, 1) for p in parts], 1)
    return TensionDistribution(
        **joined,
        corner_tensions_N=by_offset.transpose(1, 2, 0),
        bounds_N=parts[0].bounds_N,
        feasible=np.concatenate([p.feasible for p in parts]),
        singular=np.concatenate([p.singular for p in parts]),
    )


def home_tensions(robot: Robot) -> np.ndarray:
    """Tensions (4,) at rest at the home pose, for the external wrench box's centre."""
    centre = robot.wrench_box.mean(axis=1)
    return distribute_tensions(
        structure_matrix(robot, np.zeros((1, 3))),
        -centre[None, :],
        (robot.tension_min_N, robot.tension_max_N),
    ).tensions_N[0]


def home_paid_out(robot: Robot) -> np.ndarray:
    """Unstretched (paid-out) lengths (4,) at home at rest: the drums' zero. The home lengths
    themselves for rigid cables."""
    if robot.cable_axial_stiffness_N is None:
        return home_lengths(robot)
    return paid_out_lengths(robot, home_lengths(robot)[None, :], home_tensions(robot))[0]
