"""The one-term Fourier fit of a cycle (MATLAB's ``fourier1``, paper Eqs. 1–2).

``f(i) = a0 + a1·cos(w·i) + b1·sin(w·i)``, ``i = 0 … N−1`` the sample index within the cycle and
``w`` in rad/sample, all four parameters free. For a fixed ``w`` the model is linear in
``(a0, a1, b1)`` (variable projection): the four-parameter least-squares optimum is the minimum over
``w`` of the projected residual SSE(w), with ``(a0, a1, b1)`` the linear fit at that ``w``. The fit
scans SSE(w) on a coarse logarithmic grid about the start value (default ``2π/N``; the grid spans a
factor 2.5 either way, so a start off by a factor of 2 still finds the right minimum), then polishes
``w`` by a safeguarded Newton iteration on SSE'(w) = 0 with exact derivatives, bracketed by the grid
neighbours. Every step runs on all cycles of a batch at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from waistmodel.errors import InputError
from waistmodel.settings import check_param

__all__ = ["FIT_COLUMNS", "MIN_FIT_POINTS", "fit_cycles", "fit_fourier1", "fourier1"]

# fewer samples than this cannot be fitted with four parameters and a residual degree of freedom
MIN_FIT_POINTS = 5
FIT_COLUMNS = ("N", "a0", "a1", "b1", "w", "w_hz", "amplitude", "r2", "rmse")

# the coarse scan covers w_start * [1/2.5, 2.5] (a start off by a factor 2 lies well inside)
_SCAN_RATIOS = np.geomspace(1 / 2.5, 2.5, 25)
_W_MAX = 0.95 * np.pi  # below the Nyquist frequency: w and 2π − w are aliases on integer samples
_TOL = 1e-11  # relative Newton step in w at which the polish stops
_MAX_ITER = 60
_BLOCK = 256  # cycles fitted together


def fourier1(i: np.ndarray, a0: float, a1: float, b1: float, w: float) -> np.ndarray:
    """Evaluate ``a0 + a1·cos(w·i) + b1·sin(w·i)``.

    >>> float(fourier1(np.array([0.0]), 1.0, 2.0, 3.0, 0.5)[0])
    3.0
    """
    i = np.asarray(i, dtype=float)
    return a0 + a1 * np.cos(w * i) + b1 * np.sin(w * i)


def fit_fourier1(
    y: np.ndarray, w_start: float | None = None, rate_hz: float | None = None
) -> dict[str, float]:
    """Fit one cycle ``y`` (samples ``i = 0 … N−1``); see :func:`fit_cycles` for the fields.

    >>> i = np.arange(120)
    >>> fit = fit_fourier1(5 + 30 * np.cos(0.05 * i) - 4 * np.sin(0.05 * i))
    >>> round(fit["w"], 9), round(fit["amplitude"], 6)
    (0.05, 30.265492)
    """
    return fit_cycles([y], w_start=w_start, rate_hz=rate_hz).iloc[0].to_dict()


def fit_cycles(
    segments: Sequence[np.ndarray],
    w_start: float | Sequence[float] | None = None,
    rate_hz: float | None = None,
) -> pd.DataFrame:
    """Fit ``fourier1`` to every segment (one cycle of one axis each), all at once.

    Parameters
    ----------
    segments
        One 1-D array of samples per cycle (any lengths, finite values).
    w_start
        Start value(s) of ``w`` in rad/sample; default ``2π/N`` of each segment.
    rate_hz
        Sample rate, for ``w_hz = w·rate/2π``; NaN when not given.

    Returns
    -------
    pandas.DataFrame
        One row per segment: ``N``, ``a0``, ``a1``, ``b1``, ``w`` (rad/sample), ``w_hz``,
        ``amplitude`` ``a' = sqrt(a1² + b1²)``, ``r2`` (``1 − SSE/SST``) and ``rmse``
        (``sqrt(SSE/(N − 4))``, as MATLAB's goodness of fit). Segments with fewer than
        ``MIN_FIT_POINTS`` samples get NaN parameters.

    Examples
    --------
    >>> i = np.arange(100)
    >>> table = fit_cycles([3 + 20 * np.sin(0.07 * i), 40 * np.cos(0.06 * i[:90])])
    >>> table["w"].round(9).tolist()
    [0.07, 0.06]
    """
    arrays = [np.asarray(seg, dtype=float).ravel() for seg in segments]
    if not arrays:
        raise InputError("segments is empty; give at least one cycle of samples to fit")
    for k, seg in enumerate(arrays):
        if not np.isfinite(seg).all():
            raise InputError(f"segment {k} holds NaN or infinite samples; fill or drop them first")
    if rate_hz is not None:
        check_param("rate_hz", rate_hz, "Hz", exclusiveMinimum=0)
    lengths = np.array([seg.size for seg in arrays])
    if w_start is None:
        starts = 2 * np.pi / np.maximum(lengths, 1)
    else:
        starts = np.broadcast_to(np.asarray(w_start, dtype=float), lengths.shape).copy()
        if not (np.isfinite(starts).all() and (starts > 0).all() and (starts < np.pi).all()):
            raise InputError(f"w_start must lie in (0, π) rad/sample, got {w_start}")

    out = np.full((lengths.size, len(FIT_COLUMNS)), np.nan)
    out[:, 0] = lengths
    fit = lengths >= MIN_FIT_POINTS
    # blocks of similar length: little zero padding, and arrays that stay in the cache
    order = np.flatnonzero(fit)[np.argsort(lengths[fit], kind="stable")]
    for block in np.array_split(order, -(-order.size // _BLOCK)) if order.size else []:
        values, mask = _pad([arrays[k] for k in block])
        params = _polish(values, mask, starts[block])
        out[block, 1:] = _summary(values, mask, params, rate_hz)
    table = pd.DataFrame(out, columns=list(FIT_COLUMNS))
    table["N"] = lengths
    return table


def _pad(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Stack segments into (M, L) zero-padded values and a 0/1 mask."""
    width = max(a.size for a in arrays)
    values = np.zeros((len(arrays), width))
    mask = np.zeros((len(arrays), width))
    for k, seg in enumerate(arrays):
        values[k, : seg.size] = seg
        mask[k, : seg.size] = 1.0
    return values, mask


def _solve_sym3(g: np.ndarray, *rhs: np.ndarray) -> list[np.ndarray]:
    """Solve symmetric 3x3 systems ``g x = r`` (adjugate formula), broadcast over leading axes."""
    a, b, c = g[..., 0, 0], g[..., 0, 1], g[..., 0, 2]
    d, e, f = g[..., 1, 1], g[..., 1, 2], g[..., 2, 2]
    c11, c12, c13 = d * f - e * e, c * e - b * f, b * e - c * d
    c22, c23, c33 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c11 + b * c12 + c * c13
    adj = _matrix((c11, c12, c13), (c12, c22, c23), (c13, c23, c33))
    with np.errstate(divide="ignore", invalid="ignore"):
        return [np.einsum("...ij,...j->...i", adj, r) / det[..., None] for r in rhs]


def _matrix(*rows) -> np.ndarray:
    """Stack 3x3 entries (arrays of one shape) into an array of matrices (..., 3, 3)."""
    return np.stack([np.stack(row, -1) for row in rows], -2)


def _gram(n, c, s, cc, cs, ss):
    return _matrix((n, c, s), (c, cc, cs), (s, cs, ss))


def _scan(values: np.ndarray, mask: np.ndarray, w0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coarse variable-projection scan: per cycle a start w and the bracket about it.

    One logarithmic grid serves the whole batch (cos/sin tables computed once); each cycle only
    looks at the grid points within ``w0 * [1/2.5, 2.5]``. Sums use einsum's own loops, not BLAS,
    whose threads only contend on such small products when other jobs share the cores.
    """
    ratio = _SCAN_RATIOS[1] / _SCAN_RATIOS[0]
    lo, hi = w0 * _SCAN_RATIOS[0], np.minimum(w0 * _SCAN_RATIOS[-1], _W_MAX)
    count = int(np.ceil(np.log(hi.max() / lo.min()) / np.log(ratio))) + 1
    grid = lo.min() * ratio ** np.arange(count)
    index = np.arange(values.shape[1], dtype=float)
    phase = grid[:, None] * index
    cos, sin = np.cos(phase), np.sin(phase)
    last = mask.sum(-1).astype(int) - 1
    n = np.broadcast_to(last[:, None] + 1.0, (w0.size, count))
    basis = [np.cumsum(q, axis=1)[:, last].T for q in (cos, sin, cos * cos, cos * sin, sin * sin)]
    data_cos, data_sin = (np.einsum("ml,gl->mg", values, table) for table in (cos, sin))
    rhs = np.stack([np.broadcast_to(values.sum(-1)[:, None], n.shape), data_cos, data_sin], -1)
    gram = _gram(n, *basis)
    gram = gram + 1e-12 * n[..., None, None] * np.eye(3)  # w -> 0: cos ≈ 1 meets the constant
    (coef,) = _solve_sym3(gram, rhs)
    sse = (values * values).sum(-1)[:, None] - (coef * rhs).sum(-1)
    inside = (grid[None, :] >= lo[:, None] * (1 - 1e-12)) & (grid[None, :] <= hi[:, None])
    sse = np.where(inside & np.isfinite(sse), sse, np.inf)
    best = np.argmin(sse, axis=1)
    w_best = grid[best]
    bracket = np.column_stack([w_best / ratio, np.minimum(w_best * ratio, _W_MAX)])
    # start at the vertex of the parabola (in log w) through the best grid point and its neighbours
    rows = np.arange(best.size)
    left, right = sse[rows, np.maximum(best - 1, 0)], sse[rows, np.minimum(best + 1, count - 1)]
    curvature = left - 2 * sse[rows, best] + right
    with np.errstate(invalid="ignore", divide="ignore"):
        offset = 0.5 * (left - right) / curvature
    offset = np.where(np.isfinite(offset) & (curvature > 0), np.clip(offset, -0.5, 0.5), 0.0)
    return w_best * ratio**offset, bracket


def _moments(values: np.ndarray, mask: np.ndarray, weights: np.ndarray, w: np.ndarray):
    """Sums over each cycle of c, s, cc, cs, ss, yc, ys times i**0, i**1, i**2: (7, M, 3)."""
    products = np.empty((7, *values.shape))
    cos, sin = products[0], products[1]
    np.multiply(w[:, None], weights[:, 1], out=cos)
    np.sin(cos, out=sin)
    np.cos(cos, out=cos)
    cos *= mask
    sin *= mask
    np.multiply(cos, cos, out=products[2])
    np.multiply(cos, sin, out=products[3])
    np.multiply(sin, sin, out=products[4])
    np.multiply(values, cos, out=products[5])
    np.multiply(values, sin, out=products[6])
    return np.einsum("kml,lj->kmj", products, weights)  # einsum's loops, not BLAS (see _scan)


def _vp_derivatives(values, mask, weights, w):
    """Linear coefficients at ``w`` and the first two derivatives of the projected SSE."""
    m = _moments(values, mask, weights, w)
    (c0, c1, c2), (s0, s1, s2) = m[0].T, m[1].T
    (cc0, cc1, cc2), (cs0, cs1, cs2), (ss0, ss1, ss2) = m[2].T, m[3].T, m[4].T
    (yc0, yc1, yc2), (ys0, ys1, ys2) = m[5].T, m[6].T
    n = mask.sum(-1)
    zero = np.zeros_like(n)
    gram = _gram(n, c0, s0, cc0, cs0, ss0)
    b = np.stack([values.sum(-1), yc0, ys0], -1)
    db = np.stack([zero, -ys1, yc1], -1)
    d2b = np.stack([zero, -yc2, -ys2], -1)
    # A' = [0, -i s, i c], A'' = [0, -i² c, -i² s]; G' = A'ᵀA + AᵀA', G'' = A''ᵀA + AᵀA'' + 2A'ᵀA'
    dta = _matrix((zero, zero, zero), (-s1, -cs1, -ss1), (c1, cc1, cs1))
    dtd = _matrix((zero, zero, zero), (zero, ss2, -cs2), (zero, -cs2, cc2))
    d2ta = _matrix((zero, zero, zero), (-c2, -cc2, -cs2), (-s2, -cs2, -ss2))
    dg = dta + np.swapaxes(dta, -1, -2)
    d2g = d2ta + np.swapaxes(d2ta, -1, -2) + 2 * dtd
    (theta,) = _solve_sym3(gram, b)
    u = db - np.einsum("mij,mj->mi", dg, theta)
    (ginv_u,) = _solve_sym3(gram, u)
    quad = lambda mat, x: np.einsum("mi,mij,mj->m", x, mat, x)  # noqa: E731
    first = -2 * (theta * db).sum(-1) + quad(dg, theta)
    second = -(2 * (u * ginv_u).sum(-1) + 2 * (theta * d2b).sum(-1) - quad(d2g, theta))
    return theta, first, second


def _polish(values: np.ndarray, mask: np.ndarray, w0: np.ndarray) -> np.ndarray:
    """Safeguarded Newton on the projected SSE(w), all cycles at once; returns (a0, a1, b1, w)."""
    w, bracket = _scan(values, mask, w0)
    index = np.arange(values.shape[1], dtype=float)
    weights = np.column_stack([np.ones_like(index), index, index * index])
    lo, hi = bracket[:, 0].copy(), bracket[:, 1].copy()
    theta = np.zeros((w.size, 3))
    active = np.arange(w.size)
    for _ in range(_MAX_ITER):
        th, first, second = _vp_derivatives(values[active], mask[active], weights, w[active])
        theta[active] = th
        wa, la, ha = w[active], lo[active], hi[active]
        la = np.where(first < 0, wa, la)
        ha = np.where(first > 0, wa, ha)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = wa - first / second
        ok = (second > 0) & (newton > la) & (newton < ha)
        step_to = np.where(ok, newton, 0.5 * (la + ha))
        done = (second > 0) & (np.abs(newton - wa) <= _TOL * wa)
        done |= (ha - la <= _TOL * wa) | (first == 0)
        lo[active], hi[active], w[active] = la, ha, np.where(done, wa, step_to)
        active = active[~done]
        if active.size == 0:
            break
    if active.size:  # not converged within _MAX_ITER: coefficients at the last w
        theta[active] = _vp_derivatives(values[active], mask[active], weights, w[active])[0]
    return np.column_stack([theta, w])


def _summary(values, mask, params, rate_hz):
    """Columns a0 … rmse of FIT_COLUMNS from the fitted parameters (residuals recomputed)."""
    phase = params[:, 3, None] * np.arange(values.shape[1])
    a0, a1, b1 = params[:, 0, None], params[:, 1, None], params[:, 2, None]
    resid = (values - (a0 + a1 * np.cos(phase) + b1 * np.sin(phase))) * mask
    n = mask.sum(-1)
    sse = (resid * resid).sum(-1)
    mean = (values * mask).sum(-1) / n
    sst = (((values - mean[:, None]) * mask) ** 2).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(sst > 0, 1 - sse / sst, np.nan)
    rmse = np.sqrt(sse / (n - 4))
    w_hz = params[:, 3] * rate_hz / (2 * np.pi) if rate_hz is not None else np.full(n.shape, np.nan)
    amplitude = np.hypot(params[:, 1], params[:, 2])
    return np.column_stack([params, w_hz, amplitude, r2, rmse])
