"""Tension distribution of the four-cable robot (README, "Cable schedule").

Tensions ``f = f_p + λ h``: f_p the minimum-norm solution of ``A f = w`` (A the structure matrix of
:mod:`waistmodel.cables.kinematics`), h the null space of A, λ in the interval that keeps every
tension within its bounds at every corner of the external wrench box. Vectorised over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from waistmodel.cables.kinematics import N_CABLES, _as_array

__all__ = ["TensionDistribution", "distribute_tensions"]

_NULL_EPS = 1e-12  # |h_i| below this (h of unit norm): cable i takes no part in the pretension


@dataclass(frozen=True, eq=False)
class TensionDistribution:
    """Tensions ``f = f_p + λ h`` along a trajectory (all arrays have n rows).

    Attributes
    ----------
    tensions_N : (n, 4)
        Nominal tensions (for the nominal wrench) with the chosen λ.
    null_space : (n, 4)
        h: unit null-space vector of A, signed so that its components sum to ≥ 0.
    lambda_N : (n,)
        Chosen λ: the middle of ``lambda_range_N`` (0 where infeasible).
    lambda_range_N : (n, 2)
        Interval of λ keeping every tension within bounds for every wrench offset.
    worst_min_N, worst_max_N : (n, 4)
        Lowest and highest tension of each cable over the wrench offsets, with the chosen λ.
    feasible : (n,) bool
    singular : (n,) bool
        A has rank < 3 (the cables cannot hold the platform in every direction).
    binding : (n, 2) int
        0-based cables setting the lower and the upper end of the λ interval.
    """

    tensions_N: np.ndarray
    null_space: np.ndarray
    lambda_N: np.ndarray
    lambda_range_N: np.ndarray
    worst_min_N: np.ndarray
    worst_max_N: np.ndarray
    feasible: np.ndarray
    singular: np.ndarray
    binding: np.ndarray


def distribute_tensions(
    structure: np.ndarray,
    wrench: np.ndarray,
    tension_range_N: tuple[float, float],
    wrench_offsets: np.ndarray | None = None,
) -> TensionDistribution:
    """Planar tension distribution of a 4-cable, 3-DOF platform (one redundant cable).

    Solves ``A f = w`` as ``f = A⁺ w + λ h`` (h spans the null space of A). For every wrench
    ``w + offset_k`` the tension bounds give an interval of λ; their intersection is the robust
    interval, and λ is taken at its middle: the largest distance from both ends, and continuous
    along a trajectory because both ends are.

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
    wrench = _as_array(wrench, "wrench", 3)
    if wrench.shape[0] != n:
        raise ValueError(f"wrench must have {n} rows like structure, got {wrench.shape[0]}")
    f_min, f_max = (float(v) for v in tension_range_N)
    if not 0 <= f_min < f_max:
        raise ValueError(
            f"tension_range_N must be (min, max) with 0 <= min < max, got {f_min, f_max}"
        )
    offsets = (
        np.zeros((1, 3)) if wrench_offsets is None else _as_array(wrench_offsets, "offsets", 3)
    )

    cols = [structure[:, :, j] for j in range(N_CABLES)]

    def det3(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.einsum("ni,ni->n", x, np.cross(y, z))

    # null space: the generalised cross product of A's rows (signed 3 × 3 minors); by
    # Cauchy–Binet |h|² = det(A Aᵀ), so a tiny |h| also marks a rank-deficient A
    h = np.stack(
        [
            det3(cols[1], cols[2], cols[3]),
            -det3(cols[0], cols[2], cols[3]),
            det3(cols[0], cols[1], cols[3]),
            -det3(cols[0], cols[1], cols[2]),
        ],
        axis=1,
    )
    gram = np.einsum("nik,njk->nij", structure, structure)
    norm_sq = np.einsum("ni,ni->n", h, h)
    singular = norm_sq <= 1e-12 * np.prod(np.diagonal(gram, axis1=1, axis2=2), axis=1)
    gram[singular] = np.eye(3)
    h[singular] = 0.0
    h /= np.sqrt(np.where(singular, 1.0, norm_sq))[:, None]
    h *= np.where(h.sum(axis=1, keepdims=True) < 0, -1.0, 1.0)
    # A⁺ = Aᵀ (A Aᵀ)⁻¹ (n,4,3), the inverse of the symmetric 3 × 3 Gram matrix by its adjugate
    rows = [gram[:, i, :] for i in range(3)]
    adjugate = np.stack(
        [np.cross(rows[1], rows[2]), np.cross(rows[2], rows[0]), np.cross(rows[0], rows[1])], axis=1
    )
    inverse = adjugate / det3(*rows)[:, None, None]
    pinv = structure.transpose(0, 2, 1) @ inverse

    nominal = np.einsum("nij,nj->ni", pinv, wrench)  # (n,4)
    spread = pinv @ offsets.T  # (n,4,k): tension change for each wrench offset
    p_min = nominal + spread.min(axis=2)
    p_max = nominal + spread.max(axis=2)
    positive, negative = h > _NULL_EPS, h < -_NULL_EPS
    safe_h = np.where(positive | negative, h, 1.0)
    inside = (p_min >= f_min) & (p_max <= f_max)
    # f_min <= p + λ h <= f_max for every offset; a cable with h ≈ 0 takes no part
    lo_cable = np.where(
        positive,
        (f_min - p_min) / safe_h,
        np.where(negative, (f_max - p_max) / safe_h, np.where(inside, -np.inf, np.inf)),
    )
    hi_cable = np.where(
        positive,
        (f_max - p_max) / safe_h,
        np.where(negative, (f_min - p_min) / safe_h, np.where(inside, np.inf, -np.inf)),
    )
    lam_lo, lam_hi = lo_cable.max(axis=1), hi_cable.min(axis=1)
    feasible = (lam_lo <= lam_hi) & ~singular & np.isfinite(lam_lo) & np.isfinite(lam_hi)
    lam = np.where(feasible, 0.5 * (lam_lo + lam_hi), 0.0)
    shift = lam[:, None] * h
    return TensionDistribution(
        tensions_N=nominal + shift,
        null_space=h,
        lambda_N=lam,
        lambda_range_N=np.stack([lam_lo, lam_hi], axis=1),
        worst_min_N=p_min + shift,
        worst_max_N=p_max + shift,
        feasible=feasible,
        singular=singular,
        binding=np.stack([lo_cable.argmax(axis=1), hi_cable.argmin(axis=1)], axis=1),
    )
